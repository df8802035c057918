//! Point-cloud files: PCD, PLY, KITTI .bin, CSV/XYZ. Real scans from `shared/data/scans`,
//! bit-exact round trips of every encoding, and corrupt input of every kind.

use lidarpose_std::io::cloud::{
    decode_pcd, decode_ply, encode_pcd, encode_ply, read_cloud, read_csv, read_pcd, read_ply,
    write_cloud, write_pcd, write_ply, Cloud, CloudFormat, PcdEncoding, PlyEncoding,
};
use lidarpose_std::io::IoError;
use proptest::prelude::*;
use std::path::{Path, PathBuf};

#[path = "../../tests/support/prerequisites.rs"]
mod prerequisites;

const PCD_ENCODINGS: [PcdEncoding; 3] = [
    PcdEncoding::Ascii,
    PcdEncoding::Binary,
    PcdEncoding::BinaryCompressed,
];
const PLY_ENCODINGS: [PlyEncoding; 3] = [
    PlyEncoding::Ascii,
    PlyEncoding::BinaryLittleEndian,
    PlyEncoding::BinaryBigEndian,
];

/// A real scan file of `shared/data/scans`, or `None` when it is missing and
/// `LIDARPOSE_REQUIRE_FIXTURES` is not set: the checks on real data are then skipped, visibly
/// (`prerequisites::fixture`).
fn scan(name: &str) -> Option<PathBuf> {
    prerequisites::fixture(&format!("scans/{name}"))
}

/// A fresh, empty folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("clouds_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn bits(points: &[[f32; 4]]) -> Vec<[u32; 4]> {
    points.iter().map(|p| p.map(f32::to_bits)).collect()
}

/// `points` as an ascii encoding gives them back: every NaN as the canonical quiet NaN.
fn canonical_nan(points: &[[f32; 4]]) -> Vec<[f32; 4]> {
    points
        .iter()
        .map(|p| p.map(|v| if v.is_nan() { f32::NAN } else { v }))
        .collect()
}

/// Asserts that `back` is `sent` bit for bit (points, width, height).
fn assert_same(back: &Cloud, sent: &Cloud, what: &str) {
    assert_eq!(back.points.len(), sent.points.len(), "{what}: point count");
    let (b, s) = (bits(&back.points), bits(&sent.points));
    if let Some(k) = (0..b.len()).find(|&k| b[k] != s[k]) {
        panic!(
            "{what}: point {k} is {:?}, was {:?} (bits {:08x?} vs {:08x?})",
            back.points[k], sent.points[k], b[k], s[k]
        );
    }
    assert_eq!(
        (back.width, back.height),
        (sent.width, sent.height),
        "{what}: shape"
    );
}

/// A small cloud of awkward values: NaN, ±0, subnormals, extremes, infinities.
fn awkward_points() -> Vec<[f32; 4]> {
    vec![
        [1.0, -2.5, 3.25, 0.0],
        [f32::NAN, f32::NAN, f32::NAN, 7.0],
        [-0.0, 0.0, -0.0, -0.0],
        [
            f32::from_bits(1),
            -f32::from_bits(1),
            f32::MIN_POSITIVE / 3.0,
            1e-40,
        ],
        [f32::MAX, f32::MIN, f32::MIN_POSITIVE, f32::EPSILON],
        [f32::INFINITY, f32::NEG_INFINITY, 0.1, 1.0 / 3.0],
        [123456.79, -9.8765e-5, 6.02e23, 255.0],
        [0.3, 1e15, 1e-4, 9.999999e14],
    ]
}

/// 4 × 2 organized cloud of awkward values.
fn awkward_cloud() -> Cloud {
    Cloud {
        points: awkward_points(),
        has_intensity: true,
        width: 4,
        height: 2,
    }
}

fn unorganized(cloud: &Cloud) -> Cloud {
    Cloud::unorganized(cloud.points.clone(), cloud.has_intensity)
}

// ---------------------------------------------------------------- real files

#[test]
fn real_pcd_scans_have_their_points_and_plausible_values() {
    // (file, points, points at the origin, largest intensity) read off the files.
    for (name, n, at_origin, max_intensity) in [
        ("251370668.pcd", 69_088, 5032, 215.0),
        ("251371071.pcd", 69_792, 5107, 187.0),
    ] {
        let Some(path) = scan(name) else { return };
        let cloud = read_pcd(&path).unwrap();
        assert_eq!(cloud.len(), n, "{name}");
        assert_eq!((cloud.width, cloud.height), (n as u32, 1), "{name}");
        assert!(cloud.has_intensity, "{name}");
        // Binary v0.7, x y z intensity F 4: the data after the 188-byte header is the
        // points as little-endian f32, so the reader must give exactly those bits.
        let raw = std::fs::read(&path).unwrap();
        assert!(raw[..188].ends_with(b"DATA binary\n"), "{name}: header");
        assert_eq!(raw.len(), 188 + 16 * n, "{name}: file size");
        let expected: Vec<[f32; 4]> = raw[188..]
            .chunks_exact(16)
            .map(|c| {
                let f = |i: usize| f32::from_le_bytes(c[i..i + 4].try_into().unwrap());
                [f(0), f(4), f(8), f(12)]
            })
            .collect();
        assert_eq!(bits(&cloud.points), bits(&expected), "{name}");
        // Plausible: finite, within 80 m, z within a few metres of the sensor, intensities
        // whole numbers of a byte.
        let mut origin = 0;
        let mut top = 0f32;
        for p in &cloud.points {
            assert!(p.iter().all(|v| v.is_finite()), "{name}: {p:?}");
            let range = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            assert!(range < 80.0, "{name}: {p:?}");
            assert!((-4.0..12.0).contains(&p[2]), "{name}: {p:?}");
            assert!(
                (0.0..=255.0).contains(&p[3]) && p[3].fract() == 0.0,
                "{name}: {p:?}"
            );
            origin += usize::from(p[..3] == [0.0; 3]);
            top = top.max(p[3]);
        }
        assert_eq!(origin, at_origin, "{name}: points at the origin");
        assert_eq!(top, max_intensity, "{name}");
        // The same cloud through the extension dispatch.
        assert_eq!(read_cloud(&path).unwrap(), cloud);
    }
}

#[test]
fn real_csv_clouds_read_with_and_without_header() {
    // car_cloud400.csv: header `x,y,z,nx,ny,nz`, values as `a , b , c , d,e,f`.
    let Some(path) = scan("car_cloud400.csv") else {
        return;
    };
    let cloud = read_csv(&path).unwrap();
    assert_eq!(cloud.len(), 24_989);
    assert_eq!((cloud.width, cloud.height), (24_989, 1));
    assert!(!cloud.has_intensity);
    assert_eq!(cloud.points[0], [-3.5376, 0.639553, -1.37678, 0.0]);
    assert_eq!(cloud.points[24_988], [-0.0559087, 1.29374, 6.64353, 0.0]);
    let within = |c: &Cloud, lo: [f32; 3], hi: [f32; 3]| {
        c.points.iter().all(|p| {
            (0..3).all(|k| p[k].is_finite() && lo[k] <= p[k] && p[k] <= hi[k]) && p[3] == 0.0
        })
    };
    assert!(within(&cloud, [-60.0, -60.0, -11.0], [68.0, 72.0, 30.0]));
    assert_eq!(read_cloud(&path).unwrap(), cloud);

    // car_cloud401.csv: no header, three whitespace-separated columns.
    let Some(path) = scan("car_cloud401.csv") else {
        return;
    };
    let cloud = read_csv(&path).unwrap();
    assert_eq!(cloud.len(), 25_193);
    assert!(!cloud.has_intensity);
    assert_eq!(cloud.points[0], [2.6247663, 5.2711742e-2, -1.0169336, 0.0]);
    assert_eq!(
        cloud.points[25_192],
        [6.0271363e-1, 6.8006507e-3, 7.6100353, 0.0]
    );
    assert!(within(&cloud, [-59.0, -64.0, -2.0], [65.0, 73.0, 22.0]));
}

#[test]
fn real_scan_round_trips_bit_exactly_in_every_encoding() {
    let Some(path) = scan("251370668.pcd") else {
        return;
    };
    let cloud = read_pcd(&path).unwrap();
    let dir = scratch("real_round_trip");
    for enc in PCD_ENCODINGS {
        let out = dir.join(format!("{enc:?}.pcd"));
        write_pcd(&out, &cloud, enc).unwrap();
        assert_same(&read_pcd(&out).unwrap(), &cloud, &format!("PCD {enc:?}"));
    }
    // The compressed file is smaller than the binary one.
    let size = |name: &str| std::fs::metadata(dir.join(name)).unwrap().len();
    assert!(size("BinaryCompressed.pcd") < size("Binary.pcd"));
    for enc in PLY_ENCODINGS {
        let out = dir.join(format!("{enc:?}.ply"));
        write_ply(&out, &cloud, enc).unwrap();
        assert_same(&read_ply(&out).unwrap(), &cloud, &format!("PLY {enc:?}"));
    }
    let out = dir.join("scan.bin");
    write_cloud(&out, &cloud).unwrap();
    assert_same(&read_cloud(&out).unwrap(), &cloud, "KITTI bin");
    assert!(!dir.join("scan.bin.partial").exists());
}

// ---------------------------------------------------------------- round trips

#[test]
fn awkward_values_round_trip_bit_exactly_in_every_encoding() {
    let cloud = awkward_cloud();
    let dir = scratch("awkward_round_trip");
    for enc in PCD_ENCODINGS {
        let out = dir.join(format!("{enc:?}.pcd"));
        write_pcd(&out, &cloud, enc).unwrap();
        let back = read_pcd(&out).unwrap();
        assert_same(&back, &cloud, &format!("PCD {enc:?}"));
        assert!(back.has_intensity);
        assert!(!dir.join(format!("{enc:?}.pcd.partial")).exists());
    }
    // PLY has no rows: the cloud reads back unorganized.
    for enc in PLY_ENCODINGS {
        let out = dir.join(format!("{enc:?}.ply"));
        write_ply(&out, &cloud, enc).unwrap();
        assert_same(
            &read_ply(&out).unwrap(),
            &unorganized(&cloud),
            &format!("PLY {enc:?}"),
        );
    }
    let out = dir.join("awkward.bin");
    write_cloud(&out, &cloud).unwrap();
    assert_same(
        &read_cloud(&out).unwrap(),
        &unorganized(&cloud),
        "KITTI bin",
    );
}

#[test]
fn nan_payloads_survive_binary_encodings_and_read_as_nan_from_text() {
    let odd_nans = [
        f32::from_bits(0xffc0_0000),
        f32::from_bits(0x7f80_0001),
        f32::from_bits(0x7fc0_1234),
        f32::from_bits(0xffff_ffff),
    ];
    let cloud = Cloud::unorganized(vec![odd_nans, [1.0, 2.0, 3.0, 4.0]], true);
    for enc in PCD_ENCODINGS {
        let back = decode_pcd(&encode_pcd(&cloud, enc).unwrap()).unwrap();
        if enc == PcdEncoding::Ascii {
            assert_same(
                &back,
                &Cloud {
                    points: canonical_nan(&cloud.points),
                    ..cloud.clone()
                },
                "PCD ascii",
            );
        } else {
            assert_same(&back, &cloud, &format!("PCD {enc:?}"));
        }
    }
    for enc in PLY_ENCODINGS {
        let back = decode_ply(&encode_ply(&cloud, enc).unwrap()).unwrap();
        if enc == PlyEncoding::Ascii {
            assert_same(
                &back,
                &Cloud {
                    points: canonical_nan(&cloud.points),
                    ..cloud.clone()
                },
                "PLY ascii",
            );
        } else {
            assert_same(&back, &cloud, &format!("PLY {enc:?}"));
        }
    }
}

#[test]
fn empty_clouds_round_trip() {
    let empty = Cloud::unorganized(Vec::new(), true);
    for enc in PCD_ENCODINGS {
        let back = decode_pcd(&encode_pcd(&empty, enc).unwrap()).unwrap();
        assert_same(&back, &empty, &format!("PCD {enc:?}"));
    }
    for enc in PLY_ENCODINGS {
        let back = decode_ply(&encode_ply(&empty, enc).unwrap()).unwrap();
        assert_same(&back, &empty, &format!("PLY {enc:?}"));
    }
}

#[test]
fn written_files_have_the_documented_layout() {
    let cloud = Cloud::unorganized(vec![[1.0, -2.0, 0.5, 9.0]], false);
    let pcd = String::from_utf8(encode_pcd(&cloud, PcdEncoding::Ascii).unwrap()).unwrap();
    for line in [
        "FIELDS x y z intensity",
        "SIZE 4 4 4 4",
        "TYPE F F F F",
        "DATA ascii",
    ] {
        assert!(pcd.contains(line), "{line} in\n{pcd}");
    }
    assert!(pcd.ends_with("1 -2 0.5 9\n"), "{pcd}");
    let ply = String::from_utf8(encode_ply(&cloud, PlyEncoding::Ascii).unwrap()).unwrap();
    assert!(ply.starts_with("ply\nformat ascii 1.0\n"), "{ply}");
    assert!(
        ply.contains("element vertex 1\nproperty float x\n"),
        "{ply}"
    );
    assert!(ply.ends_with("end_header\n1 -2 0.5 9\n"), "{ply}");
    let be = encode_ply(&cloud, PlyEncoding::BinaryBigEndian).unwrap();
    assert_eq!(be[be.len() - 16..be.len() - 12], 1.0f32.to_be_bytes());
    let le = encode_ply(&cloud, PlyEncoding::BinaryLittleEndian).unwrap();
    assert_eq!(le[le.len() - 16..le.len() - 12], 1.0f32.to_le_bytes());
    // A cloud whose shape disagrees with its points is not written.
    let bad = Cloud {
        width: 2,
        ..cloud.clone()
    };
    assert!(matches!(
        encode_pcd(&bad, PcdEncoding::Binary),
        Err(IoError::InvalidData(_))
    ));
    assert!(matches!(
        encode_ply(&bad, PlyEncoding::Ascii),
        Err(IoError::InvalidData(_))
    ));
}

// ---------------------------------------------------------------- other layouts

#[test]
fn pcd_reads_other_field_layouts() {
    // v0.6 (no VIEWPOINT), F 8 coordinates, an `i` intensity of type U 2, padding and an
    // extra field with COUNT 3, organized 2 × 2 with a NaN point.
    let text = "# .PCD v.6\nVERSION .6\nFIELDS rgb x _ y z normal i\nSIZE 4 8 1 8 8 4 2\n\
                TYPE F F U F F F U\nCOUNT 1 1 2 1 1 3 1\nWIDTH 2\nHEIGHT 2\nPOINTS 4\nDATA ascii\n\
                0 1.5 7 7 -2 3 0 0 1 65535\n0 nan 7 7 nan nan 0 0 1 1\n\
                0 0.1 7 7 0.2 0.30000000000000004 0 0 1 2\n0 -0 7 7 1e300 5e-324 0 0 1 3\n";
    let cloud = decode_pcd(text.as_bytes()).unwrap();
    assert_eq!((cloud.width, cloud.height), (2, 2));
    assert!(cloud.has_intensity);
    assert_eq!(cloud.points[0], [1.5, -2.0, 3.0, 65535.0]);
    assert!(cloud.points[1][..3].iter().all(|v| v.is_nan()));
    assert_eq!(cloud.points[2], [0.1, 0.2, 0.3, 2.0]);
    assert_eq!(
        bits(&cloud.points[3..]),
        [[0x8000_0000, 0x7f80_0000, 0, 3f32.to_bits()]]
    );

    // Binary, `intensity` preferred over `i`, no intensity at all.
    let mut bin = b"VERSION 0.7\nFIELDS i x y z intensity\nSIZE 1 4 4 4 4\nTYPE U F F F F\n\
                    WIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n"
        .to_vec();
    bin.push(5);
    for v in [1.0f32, 2.0, 3.0, 4.0] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(decode_pcd(&bin).unwrap().points, [[1.0, 2.0, 3.0, 4.0]]);
    let xyz = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\n\
               HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1\nDATA ascii\n1 2 3";
    let cloud = decode_pcd(xyz.as_bytes()).unwrap();
    assert!(!cloud.has_intensity);
    assert_eq!(cloud.points, [[1.0, 2.0, 3.0, 0.0]]);

    // Layouts this reader refuses, clearly.
    for (fields, size, kind, why) in [
        ("x y", "4 4", "F F", "no z"),
        ("x y z", "4 4 2", "F F U", "integer z"),
        ("x y z", "4 4 4", "F F I", "integer z"),
    ] {
        let h = format!(
            "VERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {kind}\nWIDTH 1\nHEIGHT 1\n\
             POINTS 1\nDATA ascii\n1 2 3\n"
        );
        let err = decode_pcd(h.as_bytes()).unwrap_err();
        assert!(matches!(err, IoError::Unsupported { .. }), "{why}: {err}");
    }
}

#[test]
fn ply_reads_other_layouts_and_skips_other_elements() {
    // Ascii: doubles, a uchar intensity, an extra property, a face list after the vertices.
    let text = "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 3\n\
                property double x\nproperty double y\nproperty double z\nproperty float nx\n\
                property uchar intensity\nelement face 2\nproperty list uchar int vertex_indices\n\
                end_header\n0.1 0.2 0.30000000000000004 9 255\nNaN -inf 1e-50 0 0\n\
                -1 2 3 4 7\n3 0 1 2\n0\n";
    let cloud = decode_ply(text.as_bytes()).unwrap();
    assert!(cloud.has_intensity);
    assert_eq!(cloud.points[0], [0.1, 0.2, 0.3, 255.0]);
    assert!(cloud.points[1][0].is_nan());
    assert_eq!(cloud.points[1][1..], [f32::NEG_INFINITY, 0.0, 0.0]);
    assert_eq!(cloud.points[2], [-1.0, 2.0, 3.0, 7.0]);

    // Binary big-endian: an element before the vertices, x y z float, `i` as ushort.
    let mut bin = b"ply\nformat binary_big_endian 1.0\nelement camera 1\nproperty int id\n\
                    element vertex 2\nproperty float x\nproperty float y\nproperty float z\n\
                    property ushort i\nproperty list uchar float extra\nend_header\n"
        .to_vec();
    bin.extend_from_slice(&42i32.to_be_bytes());
    for (p, i) in [([1.0f32, 2.0, 3.0], 500u16), ([-0.0, f32::MAX, 1e-45], 1)] {
        for v in p {
            bin.extend_from_slice(&v.to_be_bytes());
        }
        bin.extend_from_slice(&i.to_be_bytes());
        bin.push(2);
        bin.extend_from_slice(&[0; 8]);
    }
    let cloud = decode_ply(&bin).unwrap();
    assert_eq!(
        bits(&cloud.points),
        bits(&[[1.0, 2.0, 3.0, 500.0], [-0.0, f32::MAX, 1e-45, 1.0]])
    );
    // Cut inside the last list: an error, not a shorter cloud.
    assert!(decode_ply(&bin[..bin.len() - 1]).is_err());

    // No vertex element, integer coordinates, a list intensity: refused clearly.
    for header in [
        "element face 0\nproperty list uchar int vertex_indices\n",
        "element vertex 0\nproperty int x\nproperty float y\nproperty float z\n",
        "element vertex 0\nproperty float x\nproperty float y\nproperty float z\n\
         property list uchar float intensity\n",
    ] {
        let h = format!("ply\nformat ascii 1.0\n{header}end_header\n");
        let err = decode_ply(h.as_bytes()).unwrap_err();
        assert!(
            matches!(err, IoError::Unsupported { .. }),
            "{header}: {err}"
        );
    }
}

#[test]
fn csv_variants_and_malformed_lines() {
    let dir = scratch("csv");
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    // Header by name in any order, intensity column, comments, blank lines, CRLF.
    let p = write(
        "named.csv",
        "# a comment\r\n\r\nIntensity, z ,y,x,extra\r\n9,3,2,1,0\r\n# another\r\n1,-0,nan,0.5,0\r\n",
    );
    let cloud = read_cloud(&p).unwrap();
    assert!(cloud.has_intensity);
    assert_eq!(cloud.points[0], [1.0, 2.0, 3.0, 9.0]);
    assert_eq!(bits(&cloud.points[1..])[0][0], 0.5f32.to_bits());
    assert!(cloud.points[1][1].is_nan());
    assert_eq!(cloud.points[1][2].to_bits(), (-0.0f32).to_bits());
    // No header: fourth column is intensity (.xyz, .txt are the same reader).
    let p = write("plain.xyz", "1 2 3 4\n5\t6  7 8\n");
    assert_eq!(
        read_cloud(&p).unwrap().points,
        [[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]]
    );
    let p = write("plain.txt", "1,2,3\n");
    let cloud = read_cloud(&p).unwrap();
    assert!(!cloud.has_intensity);
    assert_eq!(cloud.points, [[1.0, 2.0, 3.0, 0.0]]);
    let p = write("empty.csv", "# nothing\n\n");
    assert!(read_csv(&p).unwrap().is_empty());

    // Malformed lines, each with its line number.
    for (text, line) in [
        ("x,y,z\n1,2,3\n1,2\n", 3),
        ("x,y,z\n1,2,3\n1,2,three\n", 3),
        ("1 2 3\n\n4 5 6 7\n", 3),
        ("1,2,3\n4,,6\n", 2),
        ("a,b,c\n1,2,3\n", 1),
        ("x,2,z\n", 1),
        ("1 2\n", 1),
        ("# c\nx y z\n1 2 3\n1 2 3 \u{3}\n", 4),
    ] {
        let p = write("bad.csv", text);
        match read_csv(&p) {
            Err(IoError::Malformed { line: l, .. }) => assert_eq!(l, line, "{text:?}"),
            other => panic!("{text:?}: {other:?}"),
        }
    }
    let p = write("bad.csv", "1 2 3\n");
    std::fs::write(&p, b"1 2 3\n\xff 2 3\n").unwrap();
    assert!(matches!(
        read_csv(&p),
        Err(IoError::Malformed { line: 2, .. })
    ));
}

#[test]
fn formats_are_chosen_by_extension() {
    for (name, format) in [
        ("a.pcd", Some(CloudFormat::Pcd)),
        ("a.PLY", Some(CloudFormat::Ply)),
        ("dir.x/000001.bin", Some(CloudFormat::KittiBin)),
        ("a.csv", Some(CloudFormat::Csv)),
        ("a.xyz", Some(CloudFormat::Csv)),
        ("a.txt", Some(CloudFormat::Csv)),
        ("a.las", None),
        ("pcd", None),
    ] {
        assert_eq!(CloudFormat::from_path(Path::new(name)), format, "{name}");
    }
    let dir = scratch("extension");
    let cloud = awkward_cloud();
    assert!(matches!(
        read_cloud(&dir.join("a.las")),
        Err(IoError::Unsupported { .. })
    ));
    assert!(matches!(
        write_cloud(&dir.join("a.las"), &cloud),
        Err(IoError::Unsupported { .. })
    ));
    assert!(matches!(
        write_cloud(&dir.join("a.csv"), &cloud),
        Err(IoError::Unsupported { .. })
    ));
    assert!(matches!(
        read_cloud(&dir.join("missing.pcd")),
        Err(IoError::Io { .. })
    ));
    // .pcd and .ply through write_cloud / read_cloud.
    write_cloud(&dir.join("a.pcd"), &cloud).unwrap();
    assert_same(&read_cloud(&dir.join("a.pcd")).unwrap(), &cloud, "a.pcd");
    write_cloud(&dir.join("a.ply"), &cloud).unwrap();
    assert_same(
        &read_cloud(&dir.join("a.ply")).unwrap(),
        &unorganized(&cloud),
        "a.ply",
    );
}

// ---------------------------------------------------------------- corrupt input

/// Offset of the first data byte: just after `marker` (e.g. `DATA binary\n`).
fn data_start(bytes: &[u8], marker: &[u8]) -> usize {
    bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .unwrap()
        + marker.len()
}

/// Cut points of an ascii payload from `start`: every line start and every spot just after
/// a separator, i.e. every cut that drops at least one whole value.
fn text_cuts(bytes: &[u8], start: usize) -> Vec<usize> {
    (start..bytes.len() - 1)
        .filter(|&k| k == start || bytes[k - 1] == b'\n' || bytes[k - 1] == b' ')
        .collect()
}

fn small_cloud() -> Cloud {
    Cloud {
        points: vec![
            [1.5, -2.25, 3.0, 7.0],
            [0.1, 0.2, 0.3, 0.4],
            [f32::NAN, 1e-40, -0.0, 255.0],
        ],
        has_intensity: true,
        width: 3,
        height: 1,
    }
}

#[test]
fn truncated_pcd_files_are_errors() {
    for enc in PCD_ENCODINGS {
        let bytes = encode_pcd(&small_cloud(), enc).unwrap();
        let marker: &[u8] = match enc {
            PcdEncoding::Ascii => b"DATA ascii\n",
            PcdEncoding::Binary => b"DATA binary\n",
            PcdEncoding::BinaryCompressed => b"DATA binary_compressed\n",
        };
        let start = data_start(&bytes, marker);
        let cuts: Vec<usize> = match enc {
            PcdEncoding::Ascii => (0..start).chain(text_cuts(&bytes, start)).collect(),
            _ => (0..bytes.len()).collect(),
        };
        for cut in cuts {
            assert!(
                decode_pcd(&bytes[..cut]).is_err(),
                "PCD {enc:?} cut at {cut} of {} read as a cloud",
                bytes.len()
            );
        }
    }
}

#[test]
fn truncated_ply_files_are_errors() {
    for enc in PLY_ENCODINGS {
        let bytes = encode_ply(&small_cloud(), enc).unwrap();
        let start = data_start(&bytes, b"end_header\n");
        let cuts: Vec<usize> = match enc {
            PlyEncoding::Ascii => (0..start).chain(text_cuts(&bytes, start)).collect(),
            _ => (0..bytes.len()).collect(),
        };
        for cut in cuts {
            assert!(
                decode_ply(&bytes[..cut]).is_err(),
                "PLY {enc:?} cut at {cut} of {} read as a cloud",
                bytes.len()
            );
        }
    }
}

#[test]
fn truncated_kitti_bin_is_an_error() {
    let dir = scratch("truncated_bin");
    let path = dir.join("000000.bin");
    write_cloud(&path, &small_cloud()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    for cut in (0..bytes.len()).filter(|k| k % 16 != 0) {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        assert!(
            matches!(read_cloud(&path), Err(IoError::Truncated { .. })),
            "cut {cut}"
        );
    }
}

#[test]
fn truncated_csv_files_are_errors() {
    let dir = scratch("truncated_csv");
    let path = dir.join("cut.csv");
    let text = "x,y,z,nx,ny,nz\n-3.5376 , 0.639553 , -1.37678 , -0.060181,0.173729,0.982953\n\
                1,2,3,4,5,6\n";
    let header_end = text.find('\n').unwrap();
    // Cuts of the header before its `z`; cuts of the data that drop a field.
    let cuts = (0..header_end)
        .filter(|&k| k > 0 && !text[..k].contains('z'))
        .chain((header_end + 1..text.len() - 1).filter(|&k| text.as_bytes()[k - 1] == b','));
    for cut in cuts {
        std::fs::write(&path, &text[..cut]).unwrap();
        assert!(
            matches!(read_csv(&path), Err(IoError::Malformed { .. })),
            "cut at {cut}: {:?}",
            &text[..cut]
        );
    }
}

#[test]
fn pcd_headers_that_overstate_the_data_are_errors() {
    let cloud = small_cloud();
    for enc in PCD_ENCODINGS {
        let bytes = encode_pcd(&cloud, enc).unwrap();
        let header_end = data_start(&bytes, b"\nDATA ");
        let header = String::from_utf8(bytes[..header_end].to_vec()).unwrap();
        let data = &bytes[header_end..];
        // pcd-rs pads the POINTS value with spaces.
        let old = header
            .lines()
            .find(|l| l.starts_with("POINTS"))
            .unwrap()
            .to_string();
        for (points, width, why) in [
            ("4", "4", "one point more than the data"),
            ("1000000000000000", "1000000000000000", "a huge POINTS"),
            (
                "18446744073709551615",
                "18446744073709551615",
                "POINTS u64::MAX",
            ),
            ("3", "4", "WIDTH × HEIGHT ≠ POINTS"),
        ] {
            let h = header
                .replace(&old, &format!("POINTS {points}"))
                .replace("WIDTH 3", &format!("WIDTH {width}"));
            let mut forged = h.into_bytes();
            forged.extend_from_slice(data);
            let err = decode_pcd(&forged).unwrap_err();
            assert!(
                matches!(err, IoError::Corrupt { .. } | IoError::Malformed { .. }),
                "{enc:?}, {why}: {err}"
            );
        }
        // Huge COUNT and SIZE products overflow no arithmetic.
        for count in [
            "COUNT 1 1 1 18446744073709551615",
            "COUNT 1 1 1 4611686018427387904",
        ] {
            let h = header.replace("COUNT 1 1 1 1", count);
            let mut forged = h.into_bytes();
            forged.extend_from_slice(data);
            assert!(decode_pcd(&forged).is_err(), "{enc:?}, {count}");
        }
    }
}

#[test]
fn corrupt_binary_compressed_blocks_are_errors() {
    let cloud = small_cloud();
    let bytes = encode_pcd(&cloud, PcdEncoding::BinaryCompressed).unwrap();
    let start = data_start(&bytes, b"DATA binary_compressed\n");
    let word = |b: &[u8], at: usize| u32::from_le_bytes(b[at..at + 4].try_into().unwrap());
    let compressed = word(&bytes, start);
    let decompressed = word(&bytes, start + 4);
    assert_eq!(decompressed, 3 * 16);
    assert_eq!(bytes.len(), start + 8 + compressed as usize);
    let with = |at: usize, v: u32| {
        let mut b = bytes.clone();
        b[at..at + 4].copy_from_slice(&v.to_le_bytes());
        b
    };
    for (forged, why) in [
        (with(start, u32::MAX), "compressed size past the file"),
        (with(start, compressed - 1), "compressed size one short"),
        (
            with(start + 4, decompressed + 1),
            "decompressed size one more",
        ),
        (with(start + 4, u32::MAX), "decompressed size u32::MAX"),
        (with(start + 4, 0), "decompressed size 0"),
        (with(start, 0), "compressed size 0"),
    ] {
        let err = decode_pcd(&forged).unwrap_err();
        assert!(matches!(err, IoError::Corrupt { .. }), "{why}: {err}");
    }
    // An LZF stream error: a back reference before the first byte.
    let mut b = bytes.clone();
    b[start + 8] = 0xe0;
    assert!(matches!(decode_pcd(&b), Err(IoError::Corrupt { .. })));
    // Every single-byte change of the LZF stream is an error or a cloud of 3 points.
    for k in start + 8..bytes.len() {
        for v in [0u8, 0x1f, 0x20, 0xe0, 0xff] {
            let mut b = bytes.clone();
            b[k] = v;
            if let Ok(c) = decode_pcd(&b) {
                assert_eq!(c.len(), 3);
            }
        }
    }
}

#[test]
fn ply_headers_that_overstate_the_data_are_errors() {
    let cloud = small_cloud();
    for enc in PLY_ENCODINGS {
        let bytes = encode_ply(&cloud, enc).unwrap();
        let start = data_start(&bytes, b"end_header\n");
        let header = String::from_utf8(bytes[..start].to_vec()).unwrap();
        let data = &bytes[start..];
        for (from, to, why) in [
            ("element vertex 3", "element vertex 4", "one vertex more"),
            (
                "element vertex 3",
                "element vertex 18446744073709551615",
                "huge count",
            ),
            (
                "end_header",
                "element face 18446744073709551615\nend_header",
                "a huge element of no properties",
            ),
            (
                "end_header",
                "element face 1000000000\nproperty list uint float v\nend_header",
                "a huge element of lists",
            ),
            (
                "property float y",
                "property float y\nproperty float y",
                "a duplicate property",
            ),
        ] {
            let mut forged = header.replace(from, to).into_bytes();
            forged.extend_from_slice(data);
            let err = decode_ply(&forged).unwrap_err();
            assert!(
                matches!(err, IoError::Corrupt { .. } | IoError::Malformed { .. }),
                "{enc:?}, {why}: {err}"
            );
        }
    }
    // An ascii line with a value too many, or a value out of its type's range.
    let text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
                property float z\nproperty uchar intensity\nend_header\n1 2 3 4\n";
    for (last, line) in [("1 2 3 4 5\n", 10), ("1 2 3 256\n", 10), ("1 2 x 3\n", 10)] {
        let err = decode_ply(format!("{text}{last}").as_bytes()).unwrap_err();
        assert!(
            matches!(err, IoError::Malformed { line: l, .. } if l == line),
            "{last:?}: {err}"
        );
    }
}

#[test]
fn garbage_is_an_error_in_every_reader() {
    let dir = scratch("garbage");
    // A fixed xorshift stream: the same bytes every run.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state as u8
    };
    for len in [0usize, 1, 7, 64, 1000, 5000] {
        let garbage: Vec<u8> = (0..len).map(|_| next()).collect();
        assert!(decode_pcd(&garbage).is_err(), "PCD, {len} bytes");
        assert!(decode_ply(&garbage).is_err(), "PLY, {len} bytes");
        // (Not 1 byte: a lone `#` or space is a valid empty text cloud.)
        if len > 1 {
            let path = dir.join("garbage.csv");
            std::fs::write(&path, &garbage).unwrap();
            assert!(read_csv(&path).is_err(), "CSV, {len} bytes");
        }
    }
    // Valid headers followed by text garbage.
    let pcd = b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\n\
                POINTS 2\nDATA ascii\n1 2 3\nfoo bar baz\n";
    assert!(matches!(
        decode_pcd(pcd),
        Err(IoError::Malformed { line: 10, .. })
    ));
    let ply = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
                property float z\nend_header\n\xff\xfe\xfd\n";
    assert!(matches!(
        decode_ply(ply),
        Err(IoError::Malformed { line: 8, .. })
    ));
    // Errors name the place: the in-memory decoders say `<memory>`.
    let err = decode_pcd(b"VERSION 0.7\n").unwrap_err().to_string();
    assert!(err.starts_with("<memory>"), "{err}");
}

// ---------------------------------------------------------------- properties

/// Random clouds of any bit patterns (NaNs with payloads, subnormals, infinities),
/// organized 2 rows high when the count is even.
fn any_cloud() -> impl Strategy<Value = Cloud> {
    (
        prop::collection::vec(any::<[u32; 4]>(), 0..40),
        any::<bool>(),
    )
        .prop_map(|(raw, rows)| {
            let points: Vec<[f32; 4]> = raw.iter().map(|p| p.map(f32::from_bits)).collect();
            let n = points.len() as u32;
            let height = if rows && n % 2 == 0 && n > 0 { 2 } else { 1 };
            Cloud {
                points,
                has_intensity: true,
                width: n / height,
                height,
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn random_clouds_round_trip_in_every_encoding(cloud in any_cloud()) {
        for enc in PCD_ENCODINGS {
            let back = decode_pcd(&encode_pcd(&cloud, enc).unwrap()).unwrap();
            let want = if enc == PcdEncoding::Ascii {
                Cloud { points: canonical_nan(&cloud.points), ..cloud.clone() }
            } else {
                cloud.clone()
            };
            prop_assert_eq!(bits(&back.points), bits(&want.points), "PCD {:?}", enc);
            prop_assert_eq!((back.width, back.height), (cloud.width, cloud.height));
        }
        for enc in PLY_ENCODINGS {
            let back = decode_ply(&encode_ply(&cloud, enc).unwrap()).unwrap();
            let want = if enc == PlyEncoding::Ascii {
                canonical_nan(&cloud.points)
            } else {
                cloud.points.clone()
            };
            prop_assert_eq!(bits(&back.points), bits(&want), "PLY {:?}", enc);
        }
    }

    #[test]
    fn random_bytes_never_panic_a_decoder(
        bytes in prop::collection::vec(any::<u8>(), 0..512),
        prefix in 0usize..4,
    ) {
        // Behind a real header half the time, so that the payload code runs too.
        let headers: [&[u8]; 4] = [
            b"",
            b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4\nHEIGHT 1\nPOINTS 4\n\
              DATA binary_compressed\n",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n\
              property float y\nproperty float z\nelement face 2\n\
              property list uchar int vertex_indices\nend_header\n",
            b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
              property double z\nend_header\n",
        ];
        let mut input = headers[prefix].to_vec();
        input.extend_from_slice(&bytes);
        let _ = decode_pcd(&input);
        let _ = decode_ply(&input);
    }
}
