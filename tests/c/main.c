/*
 * A C program against include/lidarpose.h and liblidarpose.a (issue #5, must-show 2 and 3).
 *
 *   lidarpose_c_check MODEL MISMATCHED_MODEL RSE_MODEL FIXTURE_DIR FRAMES TOLERANCE
 *   lidarpose_c_check --out-of-memory MODEL      (under a limited address space)
 *   lidarpose_c_check --handles MODEL            (the handle limit)
 *   lidarpose_c_check --back-ends DRONE_MODEL FIXTURE_DIR   (the refinement's back ends)
 *
 * FIXTURE_DIR holds a short simulated sequence in the KITTI layout (velodyne/NNNNNN.bin:
 * float32 x, y, z, intensity; times.txt: seconds) and expected.txt, the Rust engine's
 * estimate for each frame ("t_ns px py pz qw qx qy qz flags"), written by
 * capi/tests/c_program.rs. The program runs the sequence through the C ABI and checks every
 * pose against the Rust engine's, and checks that bad input gets its documented status,
 * leaves the output untouched and the handle usable. FIXTURE_DIR/drone is a drone mock-up
 * sequence, run with the VLP-16 profile's defaults through MISMATCHED_MODEL (the drone model)
 * to check the axes its health word marks weak. RSE_MODEL (the range, slope and elevation
 * model) runs the same scans with cfg.modality set, against rse_expected.txt, and each model
 * with the other's modality is refused. Exit status 0 only if all passed.
 *
 * TOLERANCE bounds |C - Rust| over positions (m) and quaternions: 0 natively (the same code
 * on the same CPU gives the same bits); under valgrind tract picks other SIMD kernels for the
 * CPU valgrind emulates, and their summation order moves the last bits.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lidarpose.h"

#define CAPACITY 20000u
#define MAX_FRAMES 64

static int failures = 0;

#define CHECK(cond, ...)                                                   \
    do {                                                                   \
        if (!(cond)) {                                                     \
            failures++;                                                    \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__);           \
            fprintf(stderr, __VA_ARGS__);                                  \
            fprintf(stderr, "\n");                                         \
        }                                                                  \
    } while (0)

#define CHECK_STATUS(call, want)                                           \
    do {                                                                   \
        lidarpose_status got_ = (call);                                    \
        CHECK(got_ == (want), "%s: got %u (%s), want %u (%s)", #call,      \
              (unsigned)got_, lidarpose_status_str(got_), (unsigned)(want),   \
              lidarpose_status_str(want));                                 \
    } while (0)

/* lidarpose_last_error() names what the last failure was about. */
#define CHECK_ERROR_NAMES(text)                                                     \
    CHECK(strstr(lidarpose_last_error(), (text)) != NULL, "last_error \"%s\" lacks \"%s\"", \
          lidarpose_last_error(), (text))

typedef struct {
    uint64_t t_ns;
    double position[3];
    double orientation[4];
    uint32_t flags;
} expected_frame;

/* Reads velodyne/NNNNNN.bin into xyz (x, y, z of each float32 x, y, z, i record). */
static float *read_scan(const char *dir, int k, size_t *n) {
    char path[4096];
    snprintf(path, sizeof path, "%s/velodyne/%06d.bin", dir, k);
    FILE *f = fopen(path, "rb");
    if (!f) {
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    long bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    size_t records = (size_t)bytes / (4 * sizeof(float));
    float *xyzi = malloc(records * 4 * sizeof(float));
    float *xyz = malloc((records ? records : 1) * 3 * sizeof(float));
    if (!xyzi || !xyz || fread(xyzi, 4 * sizeof(float), records, f) != records) {
        free(xyzi);
        free(xyz);
        fclose(f);
        return NULL;
    }
    fclose(f);
    for (size_t i = 0; i < records; i++) {
        memcpy(&xyz[3 * i], &xyzi[4 * i], 3 * sizeof(float));
    }
    free(xyzi);
    *n = records;
    return xyz;
}

/* Line k of DIR/times.txt (seconds) as ns; 0 when it is missing. */
static uint64_t read_stamp_ns(const char *dir, int k) {
    char path[4096];
    snprintf(path, sizeof path, "%s/times.txt", dir);
    FILE *f = fopen(path, "r");
    double t = 0.0;
    int ok = f != NULL;
    for (int i = 0; ok && i <= k; i++) {
        ok = fscanf(f, "%lf", &t) == 1;
    }
    if (f) {
        fclose(f);
    }
    return ok ? (uint64_t)(t * 1e9 + 0.5) : 0;
}

static int read_expected_file(const char *dir, const char *name, expected_frame *out, int max) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "r");
    if (!f) {
        return -1;
    }
    int n = 0;
    while (n < max) {
        expected_frame *e = &out[n];
        unsigned long long t;
        int got = fscanf(f, "%llu %lf %lf %lf %lf %lf %lf %lf %u", &t, &e->position[0],
                         &e->position[1], &e->position[2], &e->orientation[0],
                         &e->orientation[1], &e->orientation[2], &e->orientation[3],
                         &e->flags);
        if (got != 9) {
            break;
        }
        e->t_ns = (uint64_t)t;
        n++;
    }
    fclose(f);
    return n;
}

static int same_estimate(const lidarpose_estimate *a, const lidarpose_estimate *b) {
    return memcmp(a, b, sizeof *a) == 0;
}

/* Bad input on a live handle: each call gets its status and leaves `out` untouched. */
static void check_bad_input(lidarpose *lp, const float *good, size_t n, uint64_t last_t) {
    lidarpose_estimate out, sentinel;
    memset(&sentinel, 0xA5, sizeof sentinel);
    out = sentinel;
    CHECK_STATUS(lidarpose_push_scan(NULL, good, n, last_t + 1, &out), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_push_scan(lp, NULL, n, last_t + 1, &out), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_push_scan(lp, good, n, last_t + 1, NULL), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_push_scan(lp, good, 0, last_t + 1, &out), LIDARPOSE_STATUS_EMPTY_SCAN);
    CHECK(same_estimate(&out, &sentinel), "output written on failure");

    float *big = calloc((size_t)(CAPACITY + 1) * 3, sizeof(float));
    if (big) {
        CHECK_STATUS(lidarpose_push_scan(lp, big, CAPACITY + 1, last_t + 1, &out),
                     LIDARPOSE_STATUS_SCAN_TOO_LARGE);
        CHECK_ERROR_NAMES("capacity");
        free(big);
    }
    float *nans = malloc(n * 3 * sizeof(float));
    if (nans) {
        for (size_t i = 0; i < 3 * n; i++) {
            nans[i] = NAN;
        }
        CHECK_STATUS(lidarpose_push_scan(lp, nans, n, last_t + 1, &out),
                     LIDARPOSE_STATUS_NO_VALID_POINTS);
        free(nans);
    }
    CHECK_STATUS(lidarpose_push_scan(lp, good, n, last_t, &out), LIDARPOSE_STATUS_TIME_BACKWARDS);
    CHECK_STATUS(lidarpose_push_scan(lp, good, n, last_t - 1, &out), LIDARPOSE_STATUS_TIME_BACKWARDS);
    CHECK(same_estimate(&out, &sentinel), "output written on failure");
    CHECK_STATUS(lidarpose_reset(NULL), LIDARPOSE_STATUS_NULL_POINTER);
    /* A rotation prior that is not a rotation: refused, nothing written. */
    const float not_rotation[9] = {1, 0, 0, 0, 1, 0, 0, 0, -1};
    CHECK_STATUS(lidarpose_push_scan_with_prior(lp, good, n, last_t + 1, not_rotation, &out),
                 LIDARPOSE_STATUS_INVALID_CONFIG);
    const float nan_prior[9] = {NAN, 0, 0, 0, 1, 0, 0, 0, 1};
    CHECK_STATUS(lidarpose_push_scan_with_prior(lp, good, n, last_t + 1, nan_prior, &out),
                 LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK(same_estimate(&out, &sentinel), "output written on failure");
    /* Clock jumps: refused, nothing written, the stream goes on (see the next scan). */
    CHECK_STATUS(lidarpose_push_scan(lp, good, n, UINT64_MAX, &out), LIDARPOSE_STATUS_TIME_JUMP);
    CHECK_STATUS(lidarpose_push_scan(lp, good, n, last_t + 60000000000ull + 1, &out),
                 LIDARPOSE_STATUS_TIME_JUMP);
    CHECK_ERROR_NAMES("t_ns");
    CHECK(same_estimate(&out, &sentinel), "output written on failure");
}

/* After a reset: a scan 1 ns after the previous one, a scan with one valid point and a scan of
   identical points are accepted and flagged untrusted, each with its own flag; then a flat
   plane, whose weak axes are named. */
static void check_flagged_scans(lidarpose *lp, const float *good, size_t n) {
    lidarpose_estimate est;
    CHECK_STATUS(lidarpose_reset(lp), LIDARPOSE_STATUS_OK);
    CHECK_STATUS(lidarpose_push_scan(lp, good, n, 1000, &est), LIDARPOSE_STATUS_OK);
    CHECK_STATUS(lidarpose_push_scan(lp, good, n, 1001, &est), LIDARPOSE_STATUS_OK);
    CHECK((est.health.flags & LIDARPOSE_HEALTH_FRAME_EARLY) != 0, "1 ns later: no FRAME_EARLY");
    CHECK((est.health.flags & LIDARPOSE_HEALTH_UNTRUSTED) != 0, "1 ns later: trusted");
    float *one = malloc(n * 3 * sizeof(float));
    const float *mid = good + 3 * (n / 2); /* a point near the image centre, inside the window */
    if (one) {
        for (size_t i = 0; i < 3 * n; i++) {
            one[i] = i < 3 ? mid[i] : NAN;
        }
        CHECK_STATUS(lidarpose_push_scan(lp, one, n, 500001001, &est), LIDARPOSE_STATUS_OK);
        CHECK(est.health.points_used == 1 && est.health.points_used < LIDARPOSE_HEALTH_MIN_USED_POINTS,
              "one valid point: %u used", (unsigned)est.health.points_used);
        CHECK((est.health.flags & LIDARPOSE_HEALTH_FEW_POINTS) != 0, "one valid point: no FEW_POINTS");
        for (size_t i = 3; i < 3 * n; i++) {
            one[i] = mid[i % 3];
        }
        CHECK_STATUS(lidarpose_push_scan(lp, one, n, 1000001001, &est), LIDARPOSE_STATUS_OK);
        CHECK((est.health.flags & (LIDARPOSE_HEALTH_REFINE_FAILED | LIDARPOSE_HEALTH_DEGENERATE)) != 0,
              "identical points: refinement not flagged (flags %u)", (unsigned)est.health.flags);
        CHECK((est.health.flags & LIDARPOSE_HEALTH_UNTRUSTED) != 0, "identical points: trusted");
        /* Per-axis trust: the scan's rays onto a flat plane normal to the boresight, twice. The
           in-plane translations and the turn about the boresight are the weak axes (no
           information), the weak direction lies among them, and the other three stay pinned. */
        const float plane_z = mid[2];
        for (size_t i = 0; i < n; i++) {
            const float *p = good + 3 * i;
            const float k = p[2] > 0.0f ? plane_z / p[2] : NAN;
            for (int j = 0; j < 3; j++) {
                one[3 * i + j] = p[j] * k;
            }
        }
        CHECK_STATUS(lidarpose_reset(lp), LIDARPOSE_STATUS_OK);
        CHECK_STATUS(lidarpose_push_scan(lp, one, n, 2000000000ull, &est), LIDARPOSE_STATUS_OK);
        CHECK_STATUS(lidarpose_push_scan(lp, one, n, 2500000000ull, &est), LIDARPOSE_STATUS_OK);
        const uint32_t hidden = LIDARPOSE_HEALTH_AXIS_RZ | LIDARPOSE_HEALTH_AXIS_TX | LIDARPOSE_HEALTH_AXIS_TY;
        const uint32_t seen = LIDARPOSE_HEALTH_AXIS_RX | LIDARPOSE_HEALTH_AXIS_RY | LIDARPOSE_HEALTH_AXIS_TZ;
        /* The plane's two tilts and the move along its normal stay trusted. */
        CHECK((est.health.refine_weak_axes & seen) == 0, "flat plane: weak axes 0x%x include a seen one",
              (unsigned)est.health.refine_weak_axes);
        CHECK((est.health.flags & LIDARPOSE_HEALTH_WEAK_AXIS) != 0 && est.health.refine_weak_axes == hidden,
              "flat plane: flags 0x%x, weak axes 0x%x", (unsigned)est.health.flags,
              (unsigned)est.health.refine_weak_axes);
        for (int i = 0; i < 6; i++) {
            const int weak = (hidden & (1u << i)) != 0;
            const float info = est.health.refine_axis_information[i];
            CHECK(weak ? info < LIDARPOSE_HEALTH_AXIS_MIN_INFORMATION : info > LIDARPOSE_HEALTH_AXIS_MIN_INFORMATION,
                  "flat plane: axis %d information %g", i, (double)info);
            CHECK(weak || fabsf(est.health.refine_weak_direction[i]) < 1e-3f,
                  "flat plane: weak direction component %d is %g", i,
                  (double)est.health.refine_weak_direction[i]);
        }
        free(one);
    }
}

static void check_new_failures(const char *mismatched, const char *dir) {
    lidarpose_config cfg;
    lidarpose *lp = (lidarpose *)0x1; /* must stay untouched on failure */
    CHECK_STATUS(lidarpose_config_default(LIDARPOSE_SENSOR_FLASH_LUNAR, NULL), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_config_default(7, &cfg), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_STATUS(lidarpose_config_default(LIDARPOSE_SENSOR_HDL32E + 1, &cfg),
                 LIDARPOSE_STATUS_INVALID_CONFIG);
    /* Every profile has defaults, with its own refinement setting. */
    CHECK_STATUS(lidarpose_config_default(LIDARPOSE_SENSOR_HDL32E, &cfg), LIDARPOSE_STATUS_OK);
    CHECK(cfg.sensor == LIDARPOSE_SENSOR_HDL32E && cfg.refine_iterations == 16 &&
              cfg.refine_stride == 2,
          "HDL-32E defaults: sensor %u, iterations %u, stride %u", cfg.sensor,
          cfg.refine_iterations, cfg.refine_stride);
    CHECK_STATUS(lidarpose_config_default(LIDARPOSE_SENSOR_VLP16_DRONE, &cfg), LIDARPOSE_STATUS_OK);
    CHECK(cfg.refine_iterations == 4 && cfg.refine_stride == 6, "VLP-16 refinement defaults");
    CHECK_STATUS(lidarpose_config_default(LIDARPOSE_SENSOR_FLASH_LUNAR, &cfg), LIDARPOSE_STATUS_OK);
    CHECK_STATUS(lidarpose_new(NULL, &cfg, &lp), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_new(mismatched, NULL, &lp), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_new(mismatched, &cfg, NULL), LIDARPOSE_STATUS_NULL_POINTER);

    char missing[4096];
    snprintf(missing, sizeof missing, "%s/no-such-model.onnx", dir);
    CHECK_STATUS(lidarpose_new(missing, &cfg, &lp), LIDARPOSE_STATUS_MODEL_UNREADABLE);
    CHECK(strlen(lidarpose_last_error()) > 0, "no detail for a missing model");

    char corrupt[4096];
    snprintf(corrupt, sizeof corrupt, "%s/corrupt.onnx", dir);
    CHECK_STATUS(lidarpose_new(corrupt, &cfg, &lp), LIDARPOSE_STATUS_MODEL_UNREADABLE);

    /* The drone model against the flash projection: refused at init, with the field named. */
    CHECK_STATUS(lidarpose_new(mismatched, &cfg, &lp), LIDARPOSE_STATUS_MODEL_MISMATCH);
    CHECK(strstr(lidarpose_last_error(), "lidarpose.") != NULL, "mismatch detail: %s",
          lidarpose_last_error());

    lidarpose_config bad = cfg;
    bad.has_extrinsic = 1;
    bad.extrinsic[0] = 2.0f; /* not a rotation */
    CHECK_STATUS(lidarpose_new(mismatched, &bad, &lp), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("extrinsic");
    lidarpose_config bad_refine = cfg;
    bad_refine.refine = LIDARPOSE_REFINE_MODE_PROJECTIVE;
    bad_refine.refine_iterations = 0; /* 1-16 */
    CHECK_STATUS(lidarpose_new(mismatched, &bad_refine, &lp), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("refine_iterations 0");
    bad_refine.refine = 9; /* no such mode */
    CHECK_STATUS(lidarpose_new(mismatched, &bad_refine, &lp), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("refine 9");
    CHECK_STATUS(lidarpose_config_default(7, &bad), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("sensor 7");

    /* Sizes past the documented ceilings are refused with the field and its limit named,
       before anything is allocated: the host is never aborted. */
    lidarpose_config huge = cfg;
    huge.max_points = 0xFFFFFFFFu;
    CHECK_STATUS(lidarpose_new(mismatched, &huge, &lp), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("max_points 4294967295 is above the ceiling");
    huge = cfg;
    huge.arena_bytes = (uint64_t)1 << 40; /* 1 TiB */
    CHECK_STATUS(lidarpose_new(mismatched, &huge, &lp), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("arena_bytes 1099511627776 is above the ceiling");
    huge.arena_bytes = UINT64_MAX;
    CHECK_STATUS(lidarpose_new(mismatched, &huge, &lp), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("arena_bytes");
    CHECK_STATUS(lidarpose_new(NULL, &cfg, &lp), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_ERROR_NAMES("model_path is null");
    CHECK(lp == (lidarpose *)0x1, "handle written on failure");
    lidarpose_free(NULL); /* accepted */
}

/* The model's digest: a handle reports it, and a config that expects it accepts the file
   while one that expects any other digest refuses it. */
static void check_model_digest(lidarpose *lp, const char *model, const lidarpose_config *base) {
    uint8_t digest[32] = {0};
    CHECK_STATUS(lidarpose_model_digest(NULL, digest), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_model_digest(lp, NULL), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_model_digest(lp, digest), LIDARPOSE_STATUS_OK);
    int nonzero = 0;
    for (int i = 0; i < 32; i++) {
        nonzero |= digest[i];
    }
    CHECK(nonzero, "the model digest is all zero");
    lidarpose_config cfg = *base;
    cfg.has_expected_sha256 = 1;
    memcpy(cfg.expected_sha256, digest, sizeof digest);
    lidarpose *checked = NULL;
    CHECK_STATUS(lidarpose_new(model, &cfg, &checked), LIDARPOSE_STATUS_OK);
    lidarpose_free(checked);
    cfg.expected_sha256[7] ^= 0x01;
    lidarpose *refused = (lidarpose *)0x1;
    CHECK_STATUS(lidarpose_new(model, &cfg, &refused), LIDARPOSE_STATUS_MODEL_DIGEST_MISMATCH);
    CHECK_ERROR_NAMES("SHA-256");
    CHECK(refused == (lidarpose *)0x1, "handle written on a digest mismatch");
}

/* A wrong rotation prior does not win (issue #17, finding 6): with a prior 3 deg off, the
   refinement also runs from the network's seed and keeps that result, so the pose is the
   one the same pair gets without a prior, bit for bit, and the prior is flagged. */
static void check_wrong_prior(lidarpose *lp, const char *dir, const expected_frame *e) {
    size_t n0 = 0, n1 = 0;
    float *s0 = read_scan(dir, 0, &n0), *s1 = read_scan(dir, 1, &n1);
    CHECK(s0 && s1, "cannot read scans 0 and 1");
    if (s0 && s1) {
        const float c = cosf(3.0f * 3.14159265f / 180.0f), s = sinf(3.0f * 3.14159265f / 180.0f);
        const float off[9] = {1, 0, 0, 0, c, -s, 0, s, c}; /* 3 deg about x */
        lidarpose_estimate plain, prior;
        CHECK_STATUS(lidarpose_reset(lp), LIDARPOSE_STATUS_OK);
        CHECK_STATUS(lidarpose_push_scan(lp, s0, n0, e[0].t_ns, &plain), LIDARPOSE_STATUS_OK);
        CHECK_STATUS(lidarpose_push_scan(lp, s1, n1, e[1].t_ns, &plain), LIDARPOSE_STATUS_OK);
        CHECK_STATUS(lidarpose_reset(lp), LIDARPOSE_STATUS_OK);
        CHECK_STATUS(lidarpose_push_scan(lp, s0, n0, e[0].t_ns, &prior), LIDARPOSE_STATUS_OK);
        CHECK_STATUS(lidarpose_push_scan_with_prior(lp, s1, n1, e[1].t_ns, off, &prior),
                     LIDARPOSE_STATUS_OK);
        CHECK((plain.health.flags & LIDARPOSE_HEALTH_PRIOR_OVERRULED) == 0, "overruled without a prior");
        CHECK((prior.health.flags & LIDARPOSE_HEALTH_PRIOR_OVERRULED) != 0 &&
                  (prior.health.flags & LIDARPOSE_HEALTH_PRIOR_DISAGREES) != 0 &&
                  (prior.health.flags & LIDARPOSE_HEALTH_REFINED) != 0,
              "3 deg prior: flags 0x%x", (unsigned)prior.health.flags);
        CHECK(memcmp(plain.rotation, prior.rotation, sizeof plain.rotation) == 0 &&
                  memcmp(plain.translation, prior.translation, sizeof plain.translation) == 0,
              "the wrong prior changed the pose: T %g %g %g against %g %g %g", prior.translation[0],
              prior.translation[1], prior.translation[2], plain.translation[0], plain.translation[1],
              plain.translation[2]);
    }
    free(s0);
    free(s1);
}

/* Memory per handle (issue #17, finding 3): the size a model and config need, refused at
   init when the arena is smaller (with the size named), and each handle's own figures. */
static void check_arena(const char *model, const char *dir, const lidarpose_config *base) {
    uint64_t needed = 0;
    CHECK_STATUS(lidarpose_arena_bytes_needed(NULL, base, &needed), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_arena_bytes_needed(model, NULL, &needed), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_arena_bytes_needed(model, base, NULL), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_arena_bytes_needed(model, base, &needed), LIDARPOSE_STATUS_OK);
    /* arena_bytes 0 is the default, 32 MiB: the shipped model needs far less. */
    CHECK(needed > 0 && needed < ((uint64_t)32 << 20), "arena_bytes_needed %llu",
          (unsigned long long)needed);

    lidarpose_config cfg = *base;
    cfg.arena_bytes = needed / 4;
    lidarpose *small = (lidarpose *)0x1;
    CHECK_STATUS(lidarpose_new(model, &cfg, &small), LIDARPOSE_STATUS_ARENA_EXHAUSTED);
    char named[64];
    snprintf(named, sizeof named, "need %llu bytes", (unsigned long long)needed);
    CHECK_ERROR_NAMES(named);
    CHECK(small == (lidarpose *)0x1, "handle written on a too-small arena");

    cfg.arena_bytes = needed;
    lidarpose *lp = NULL;
    CHECK_STATUS(lidarpose_new(model, &cfg, &lp), LIDARPOSE_STATUS_OK);
    if (!lp) {
        return;
    }
    lidarpose_arena_stats a = {0};
    CHECK_STATUS(lidarpose_handle_arena(NULL, &a), LIDARPOSE_STATUS_NULL_POINTER);
    CHECK_STATUS(lidarpose_handle_arena(lp, NULL), LIDARPOSE_STATUS_NULL_POINTER);
    for (int k = 0; k < 4; k++) {
        size_t n = 0;
        float *xyz = read_scan(dir, k, &n);
        if (!xyz) {
            break;
        }
        lidarpose_estimate est;
        CHECK_STATUS(lidarpose_push_scan(lp, xyz, n, 1000000000ull + 100000000ull * (uint64_t)k, &est),
                     LIDARPOSE_STATUS_OK);
        free(xyz);
    }
    CHECK_STATUS(lidarpose_handle_arena(lp, &a), LIDARPOSE_STATUS_OK);
    CHECK(a.capacity == needed && a.high_water > 0 && a.high_water <= a.capacity && a.overflows == 0,
          "handle arena: capacity %llu, high-water %llu, overflows %llu", (unsigned long long)a.capacity,
          (unsigned long long)a.high_water, (unsigned long long)a.overflows);
    printf("arena: needed %llu bytes, high-water after 4 frames %llu\n", (unsigned long long)needed,
           (unsigned long long)a.high_water);
    lidarpose_free(lp);
}

/* Run with the address space limited (capi/tests/c_program.rs: ulimit -v): an arena the
   system cannot give is LIDARPOSE_STATUS_OUT_OF_MEMORY with the field named, never an abort,
   and the same process then makes a handle with an arena it can give. */
/* The VLP-16 profile's defaults on the drone mock-up (DIR/drone): its solution remapping leaves
 * the axes the pair cannot fix at the network's value, and the health word marks them weak:
 * the move along the track (z, across the rings) and the turns about x and y; the range axis
 * x stays trusted. */
static void check_drone_weak_axes(const char *drone_model, const char *dir) {
    char seq[2048];
    if (snprintf(seq, sizeof seq, "%s/drone", dir) >= (int)sizeof seq) {
        CHECK(0, "drone: fixture path too long");
        return;
    }
    lidarpose_config cfg;
    CHECK_STATUS(lidarpose_config_default(LIDARPOSE_SENSOR_VLP16_DRONE, &cfg), LIDARPOSE_STATUS_OK);
    lidarpose *lp = NULL;
    lidarpose_status s = lidarpose_new(drone_model, &cfg, &lp);
    CHECK(s == LIDARPOSE_STATUS_OK, "drone lidarpose_new: %s (%s)", lidarpose_status_str(s),
          lidarpose_last_error());
    if (s != LIDARPOSE_STATUS_OK) {
        return;
    }
    const uint32_t weak = LIDARPOSE_HEALTH_AXIS_RX | LIDARPOSE_HEALTH_AXIS_RY | LIDARPOSE_HEALTH_AXIS_TZ;
    int frames = 0, refined = 0;
    for (int k = 0;; k++) {
        size_t n = 0;
        float *xyz = read_scan(seq, k, &n);
        if (!xyz) {
            break;
        }
        lidarpose_estimate est;
        CHECK_STATUS(lidarpose_push_scan(lp, xyz, n, read_stamp_ns(seq, k), &est), LIDARPOSE_STATUS_OK);
        free(xyz);
        frames++;
        if (k == 0 || !(est.health.flags & LIDARPOSE_HEALTH_REFINED)) {
            continue;
        }
        refined++;
        CHECK((est.health.flags & LIDARPOSE_HEALTH_WEAK_AXIS) != 0 &&
                  (est.health.refine_weak_axes & weak) == weak &&
                  (est.health.refine_weak_axes & LIDARPOSE_HEALTH_AXIS_TX) == 0,
              "drone frame %d: flags 0x%x, weak axes 0x%x", k, (unsigned)est.health.flags,
              (unsigned)est.health.refine_weak_axes);
    }
    CHECK(frames >= 3 && refined == frames - 1, "drone: %d frames, %d refined", frames, refined);
    lidarpose_free(lp);
}

static int read_expected(const char *dir, expected_frame *out, int max) {
    return read_expected_file(dir, "expected.txt", out, max);
}

/* The paper's range, slope and elevation modality (RSE_MODEL, models/flight_rse.onnx): the
 * same lidarpose_new with cfg.modality = LIDARPOSE_INPUT_MODALITY_RSE runs it on the lunar
 * fixture and matches the Rust engine's poses (rse_expected.txt) to TOLERANCE; either model
 * with the other's modality is refused with LIDARPOSE_STATUS_MODALITY_MISMATCH, and
 * last_error names both modalities; a modality out of range, or rse on a spinning sensor, is
 * an invalid configuration naming the field. */
static void check_rse_modality(const char *rse_model, const char *depth_model, const char *dir,
                               double tolerance) {
    lidarpose_config cfg;
    CHECK_STATUS(lidarpose_config_default(LIDARPOSE_SENSOR_FLASH_LUNAR, &cfg), LIDARPOSE_STATUS_OK);
    CHECK(cfg.modality == LIDARPOSE_INPUT_MODALITY_DEPTH, "default modality %u", (unsigned)cfg.modality);
    lidarpose *lp = (lidarpose *)0x1;
    CHECK_STATUS(lidarpose_new(rse_model, &cfg, &lp), LIDARPOSE_STATUS_MODALITY_MISMATCH);
    CHECK_ERROR_NAMES("modality (lidarpose.modality) is rse");
    CHECK_ERROR_NAMES("the configuration's is depth");
    CHECK(lp == (lidarpose *)0x1, "handle written on MODALITY_MISMATCH");
    cfg.modality = LIDARPOSE_INPUT_MODALITY_RSE;
    CHECK_STATUS(lidarpose_new(depth_model, &cfg, &lp), LIDARPOSE_STATUS_MODALITY_MISMATCH);
    CHECK_ERROR_NAMES("modality (lidarpose.modality) is depth");
    CHECK_ERROR_NAMES("the configuration's is rse");
    cfg.modality = 2;
    CHECK_STATUS(lidarpose_new(rse_model, &cfg, &lp), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("modality 2");
    lidarpose_config spinning;
    CHECK_STATUS(lidarpose_config_default(LIDARPOSE_SENSOR_VLP16_DRONE, &spinning), LIDARPOSE_STATUS_OK);
    spinning.modality = LIDARPOSE_INPUT_MODALITY_RSE;
    CHECK_STATUS(lidarpose_new(rse_model, &spinning, &lp), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("vlp16-drone");

    expected_frame expected[MAX_FRAMES];
    int frames = read_expected_file(dir, "rse_expected.txt", expected, MAX_FRAMES);
    CHECK(frames >= 3, "rse_expected.txt has %d frames", frames);
    cfg.modality = LIDARPOSE_INPUT_MODALITY_RSE;
    cfg.max_points = CAPACITY;
    lp = NULL;
    lidarpose_status s = lidarpose_new(rse_model, &cfg, &lp);
    CHECK(s == LIDARPOSE_STATUS_OK, "rse lidarpose_new: %s (%s)", lidarpose_status_str(s),
          lidarpose_last_error());
    if (s != LIDARPOSE_STATUS_OK) {
        return;
    }
    double worst = 0.0;
    for (int k = 0; k < frames; k++) {
        size_t n = 0;
        float *xyz = read_scan(dir, k, &n);
        CHECK(xyz != NULL, "rse: cannot read scan %d", k);
        if (!xyz) {
            break;
        }
        lidarpose_estimate est;
        CHECK_STATUS(lidarpose_push_scan(lp, xyz, n, expected[k].t_ns, &est), LIDARPOSE_STATUS_OK);
        free(xyz);
        for (int i = 0; i < 3; i++) {
            worst = fmax(worst, fabs(est.position[i] - expected[k].position[i]));
        }
        for (int i = 0; i < 4; i++) {
            worst = fmax(worst, fabs(est.orientation[i] - expected[k].orientation[i]));
        }
        CHECK(est.health.flags == expected[k].flags, "rse frame %d: flags %u, Rust %u", k,
              (unsigned)est.health.flags, (unsigned)expected[k].flags);
    }
    CHECK(worst <= tolerance, "rse: |C - Rust| = %.3g over %d frames, tolerance %.3g", worst,
          frames, tolerance);
    printf("rse modality: %d frames, max |C - Rust| = %.3g; mismatches refused\n", frames, worst);
    lidarpose_free(lp);
}

static int check_out_of_memory(const char *model) {
    lidarpose_config cfg;
    lidarpose_config_default(LIDARPOSE_SENSOR_FLASH_LUNAR, &cfg);
    cfg.arena_bytes = (uint64_t)4 << 30; /* the ceiling: valid, but over the limit */
    lidarpose *lp = (lidarpose *)0x1;
    CHECK_STATUS(lidarpose_new(model, &cfg, &lp), LIDARPOSE_STATUS_OUT_OF_MEMORY);
    CHECK_ERROR_NAMES("arena_bytes");
    CHECK(lp == (lidarpose *)0x1, "handle written on out-of-memory");
    cfg.arena_bytes = 0; /* the default, 32 MiB */
    lp = NULL;
    CHECK_STATUS(lidarpose_new(model, &cfg, &lp), LIDARPOSE_STATUS_OK);
    lidarpose_free(lp);
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("out of memory: refused with a status, then a handle made\n");
    return 0;
}

/* The refinement's back ends and deskew (lidarpose_config.refine_back_end, refine_deskew):
 * the drone sequence (FIXTURE_DIR/drone) through the VLP-16 profile with the local map, with
 * the older scan then the map, and with the sweep deskewed, each against the Rust engine's
 * poses of the same setting (drone/map_expected.txt, both_expected.txt, deskew_expected.txt,
 * which capi/tests/c_program.rs checks differ from one another and from the default's), bit
 * for bit. A value out of range, and deskew on the flash profile, are refused at
 * lidarpose_new with LIDARPOSE_STATUS_INVALID_CONFIG naming the field. */
static int check_back_ends(const char *drone_model, const char *dir) {
    char seq[2048];
    if (snprintf(seq, sizeof seq, "%s/drone", dir) >= (int)sizeof seq) {
        CHECK(0, "back ends: fixture path too long");
        return 1;
    }
    const struct {
        const char *expected;
        uint32_t back_end, deskew;
    } settings[] = {
        {"map_expected.txt", LIDARPOSE_REFINE_BACK_END_LOCAL_MAP, LIDARPOSE_REFINE_DESKEW_DEFAULT},
        {"both_expected.txt", LIDARPOSE_REFINE_BACK_END_BOTH, LIDARPOSE_REFINE_DESKEW_DEFAULT},
        {"deskew_expected.txt", LIDARPOSE_REFINE_BACK_END_PAIR, LIDARPOSE_REFINE_DESKEW_ON},
    };
    for (size_t i = 0; i < sizeof settings / sizeof settings[0]; i++) {
        expected_frame expected[MAX_FRAMES];
        int frames = read_expected_file(seq, settings[i].expected, expected, MAX_FRAMES);
        CHECK(frames >= 3, "%s has %d frames", settings[i].expected, frames);
        lidarpose_config cfg;
        CHECK_STATUS(lidarpose_config_default(LIDARPOSE_SENSOR_VLP16_DRONE, &cfg), LIDARPOSE_STATUS_OK);
        CHECK(cfg.refine_back_end == LIDARPOSE_REFINE_BACK_END_DEFAULT &&
                  cfg.refine_deskew == LIDARPOSE_REFINE_DESKEW_DEFAULT,
              "config defaults: back end %u, deskew %u", (unsigned)cfg.refine_back_end,
              (unsigned)cfg.refine_deskew);
        cfg.refine_back_end = settings[i].back_end;
        cfg.refine_deskew = settings[i].deskew;
        lidarpose *lp = NULL;
        lidarpose_status s = lidarpose_new(drone_model, &cfg, &lp);
        CHECK(s == LIDARPOSE_STATUS_OK, "%s: lidarpose_new: %s (%s)", settings[i].expected,
              lidarpose_status_str(s), lidarpose_last_error());
        if (s != LIDARPOSE_STATUS_OK) {
            continue;
        }
        int refined = 0;
        for (int k = 0; k < frames; k++) {
            size_t n = 0;
            float *xyz = read_scan(seq, k, &n);
            CHECK(xyz != NULL, "%s: cannot read scan %d", settings[i].expected, k);
            if (!xyz) {
                break;
            }
            lidarpose_estimate est;
            CHECK_STATUS(lidarpose_push_scan(lp, xyz, n, expected[k].t_ns, &est), LIDARPOSE_STATUS_OK);
            free(xyz);
            refined += (est.health.flags & LIDARPOSE_HEALTH_REFINED) != 0;
            int same = est.health.flags == expected[k].flags;
            for (int j = 0; j < 3; j++) {
                same = same && est.position[j] == expected[k].position[j];
            }
            for (int j = 0; j < 4; j++) {
                same = same && est.orientation[j] == expected[k].orientation[j];
            }
            CHECK(same, "%s frame %d: pose or flags differ from the Rust engine's", settings[i].expected, k);
        }
        CHECK(refined >= frames - 2, "%s: %d of %d frames refined", settings[i].expected, refined, frames);
        lidarpose_free(lp);
    }
    lidarpose_config bad;
    lidarpose *untouched = (lidarpose *)0x1;
    lidarpose_config_default(LIDARPOSE_SENSOR_VLP16_DRONE, &bad);
    bad.refine_back_end = 4;
    CHECK_STATUS(lidarpose_new(drone_model, &bad, &untouched), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("refine_back_end 4");
    lidarpose_config_default(LIDARPOSE_SENSOR_VLP16_DRONE, &bad);
    bad.refine_deskew = 3;
    CHECK_STATUS(lidarpose_new(drone_model, &bad, &untouched), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("refine_deskew 3");
    lidarpose_config_default(LIDARPOSE_SENSOR_FLASH_LUNAR, &bad);
    bad.refine_deskew = LIDARPOSE_REFINE_DESKEW_ON;
    CHECK_STATUS(lidarpose_new(drone_model, &bad, &untouched), LIDARPOSE_STATUS_INVALID_CONFIG);
    CHECK_ERROR_NAMES("refine_deskew 2");
    CHECK(untouched == (lidarpose *)0x1, "handle written on a refused configuration");
    if (failures) {
        fprintf(stderr, "%d back-end check(s) failed\n", failures);
        return 1;
    }
    printf("back ends: map, both and deskew match the Rust engine; bad settings refused\n");
    return 0;
}

/* At most 64 handles hold a frame arena at once (the header's memory section): the 65th
 * lidarpose_new is LIDARPOSE_STATUS_TOO_MANY_HANDLES, names the field and leaves the handle
 * untouched; freeing one handle lets the next one in. */
#define HANDLE_LIMIT 64
static int check_handle_limit(const char *model) {
    lidarpose_config cfg;
    lidarpose_config_default(LIDARPOSE_SENSOR_FLASH_LUNAR, &cfg);
    uint64_t need = 0;
    CHECK_STATUS(lidarpose_arena_bytes_needed(model, &cfg, &need), LIDARPOSE_STATUS_OK);
    cfg.arena_bytes = need;
    lidarpose *held[HANDLE_LIMIT + 1] = {0};
    int made = 0;
    lidarpose_status s = LIDARPOSE_STATUS_OK;
    while (made <= HANDLE_LIMIT) {
        s = lidarpose_new(model, &cfg, &held[made]);
        if (s != LIDARPOSE_STATUS_OK) {
            break;
        }
        made++;
    }
    CHECK(made == HANDLE_LIMIT, "%d handles made before a refusal, the limit is %d", made, HANDLE_LIMIT);
    CHECK_STATUS(s, LIDARPOSE_STATUS_TOO_MANY_HANDLES);
    CHECK_ERROR_NAMES("arena_bytes");
    lidarpose *untouched = (lidarpose *)0x1;
    CHECK_STATUS(lidarpose_new(model, &cfg, &untouched), LIDARPOSE_STATUS_TOO_MANY_HANDLES);
    CHECK(untouched == (lidarpose *)0x1, "handle written on TOO_MANY_HANDLES");
    if (made > 0) {
        lidarpose_free(held[made - 1]);
        held[made - 1] = NULL;
        CHECK_STATUS(lidarpose_new(model, &cfg, &held[made - 1]), LIDARPOSE_STATUS_OK);
    }
    for (int i = 0; i < made; i++) {
        lidarpose_free(held[i]);
    }
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("handle limit: %d handles, the next refused with TOO_MANY_HANDLES, a freed slot reused\n",
           made);
    return 0;
}

int main(int argc, char **argv) {
    if (argc == 3 && strcmp(argv[1], "--out-of-memory") == 0) {
        return check_out_of_memory(argv[2]);
    }
    if (argc == 3 && strcmp(argv[1], "--handles") == 0) {
        return check_handle_limit(argv[2]);
    }
    if (argc == 4 && strcmp(argv[1], "--back-ends") == 0) {
        return check_back_ends(argv[2], argv[3]);
    }
    if (argc != 7) {
        fprintf(stderr, "usage: %s MODEL MISMATCHED_MODEL RSE_MODEL FIXTURE_DIR FRAMES TOLERANCE\n"
                        "       %s --out-of-memory MODEL\n"
                        "       %s --handles MODEL\n"
                        "       %s --back-ends DRONE_MODEL FIXTURE_DIR\n", argv[0], argv[0], argv[0], argv[0]);
        return 2;
    }
    const char *model = argv[1], *mismatched = argv[2], *rse_model = argv[3], *dir = argv[4];
    int frames = atoi(argv[5]);
    double tolerance = atof(argv[6]);
    printf("%s\n", lidarpose_version());
    for (uint32_t s = 0; s <= LIDARPOSE_STATUS_MODALITY_MISMATCH; s++) {
        CHECK(lidarpose_status_str(s) != NULL, "status_str(%u) is null", (unsigned)s);
    }
    check_new_failures(mismatched, dir);
    check_drone_weak_axes(mismatched, dir);
    check_rse_modality(rse_model, model, dir, tolerance);

    expected_frame expected[MAX_FRAMES];
    int n_expected = read_expected(dir, expected, MAX_FRAMES);
    CHECK(n_expected >= frames, "expected.txt has %d frames, %d asked", n_expected, frames);
    if (n_expected < frames) {
        return 1;
    }

    lidarpose_config cfg;
    lidarpose_config_default(LIDARPOSE_SENSOR_FLASH_LUNAR, &cfg);
    cfg.max_points = CAPACITY;
    lidarpose *lp = NULL;
    lidarpose_status s = lidarpose_new(model, &cfg, &lp);
    CHECK(s == LIDARPOSE_STATUS_OK, "lidarpose_new: %s (%s)", lidarpose_status_str(s),
          lidarpose_last_error());
    if (s != LIDARPOSE_STATUS_OK) {
        return 1;
    }

    double worst = 0.0;
    for (int k = 0; k < frames; k++) {
        size_t n = 0;
        float *xyz = read_scan(dir, k, &n);
        CHECK(xyz != NULL, "cannot read scan %d", k);
        if (!xyz) {
            break;
        }
        const expected_frame *e = &expected[k];
        if (k == frames / 2) {
            check_bad_input(lp, xyz, n, expected[k - 1].t_ns);
        }
        lidarpose_estimate est;
        CHECK_STATUS(lidarpose_push_scan(lp, xyz, n, e->t_ns, &est), LIDARPOSE_STATUS_OK);
        free(xyz);
        for (int i = 0; i < 3; i++) {
            worst = fmax(worst, fabs(est.position[i] - e->position[i]));
        }
        for (int i = 0; i < 4; i++) {
            worst = fmax(worst, fabs(est.orientation[i] - e->orientation[i]));
        }
        CHECK(est.health.flags == e->flags, "frame %d: flags %u, Rust %u", k, (unsigned)est.health.flags,
              (unsigned)e->flags);
        CHECK((k == 0) == ((est.health.flags & LIDARPOSE_HEALTH_RESET) != 0), "frame %d: reset flag", k);
        /* The shipped default refines every pair of this cratered descent. */
        CHECK((k == 0) != ((est.health.flags & LIDARPOSE_HEALTH_REFINED) != 0), "frame %d: refined flag", k);
        CHECK(est.health.points_used > 0 && est.health.points_in == n, "frame %d: point counts", k);
        if (k > 0) {
            /* Per-axis trust: every axis of the cratered descent is pinned, and the weak
             * direction is a unit 6-vector. */
            double norm = 0.0;
            for (int i = 0; i < 6; i++) {
                norm += (double)est.health.refine_weak_direction[i] * est.health.refine_weak_direction[i];
                CHECK(isfinite(est.health.refine_axis_sigma[i]) && est.health.refine_axis_sigma[i] > 0.0f,
                      "frame %d: axis %d sigma %g", k, i, (double)est.health.refine_axis_sigma[i]);
                /* Under the weak-axis limits: degrees for the turns, metres for the moves. */
                const double limit = i < 3 ? LIDARPOSE_HEALTH_AXIS_SIGMA_DEG * 3.14159265358979 / 180.0
                                           : LIDARPOSE_HEALTH_AXIS_SIGMA_M;
                CHECK(est.health.refine_axis_sigma[i] < limit, "frame %d: axis %d sigma %g over %g", k, i,
                      (double)est.health.refine_axis_sigma[i], limit);
            }
            CHECK(fabs(norm - 1.0) < 1e-4, "frame %d: weak direction norm %g", k, norm);
            CHECK(est.health.refine_weak_axes == 0 && (est.health.flags & LIDARPOSE_HEALTH_WEAK_AXIS) == 0,
                  "frame %d: weak axes 0x%x", k, (unsigned)est.health.refine_weak_axes);
        }
    }
    CHECK(worst <= tolerance, "C and Rust poses differ by %g (tolerance %g)", worst, tolerance);
    printf("frames %d, worst |C - Rust| over position and quaternion: %.3g\n", frames, worst);

    /* reset: the next scan starts a new sequence at W = L(0). */
    CHECK_STATUS(lidarpose_reset(lp), LIDARPOSE_STATUS_OK);
    size_t n = 0;
    float *xyz = read_scan(dir, 0, &n);
    if (xyz) {
        lidarpose_estimate est;
        CHECK_STATUS(lidarpose_push_scan(lp, xyz, n, 1, &est), LIDARPOSE_STATUS_OK);
        CHECK((est.health.flags & LIDARPOSE_HEALTH_RESET) != 0, "no reset flag after reset");
        CHECK(est.position[0] == 0.0 && est.position[1] == 0.0 && est.position[2] == 0.0,
              "W is not L(0) after reset");
        free(xyz);
    }
    xyz = read_scan(dir, 1, &n);
    if (xyz) {
        check_flagged_scans(lp, xyz, n);
        free(xyz);
    }
    check_wrong_prior(lp, dir, expected);
    check_model_digest(lp, model, &cfg);
    lidarpose_free(lp);
    check_arena(model, dir, &cfg);

    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("all checks passed\n");
    return 0;
}
