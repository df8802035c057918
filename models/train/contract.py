"""The model contract's shared facts (DESIGN.md, "Model contract"; contract 2 of issue #18),
torch-free so that golden.py and split_alignment.py need no more than onnx and onnxruntime:
the version, the alignment's feature count (lidarpose-core's `align::FEATURES`), the
boresight plane of a projection and the `lidarpose.align_levels` text of a pyramid."""

CONTRACT = "2"

# u_r, u_c, c, α, β, γ, the last fit's rms residual, the fraction of pixels used, the first
# fit's rms residual.
ALIGN_FEATURES = 9


def boresight_plane(projection):
    """The plane that looks along the boresight (the window centre's axis): XY for the
    lunar flash (centre on +z), YZ for the drone's VLP-16 (centre on +x)."""
    axis = max(range(3), key=lambda i: abs(projection["centre"][i]))
    return {2: 0, 1: 1, 0: 2}[axis]


def align_levels(levels):
    """`lidarpose.align_levels` of a pyramid ((cell, steps) per level): "4x1,2x1,1x2"."""
    return ",".join(f"{p}x{s}" for p, s in levels)
