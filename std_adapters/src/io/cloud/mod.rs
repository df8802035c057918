//! Point-cloud files: PCD, PLY, KITTI .bin and CSV/XYZ (being written; see issue #6).
