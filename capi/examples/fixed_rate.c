/*
 * A fixed-rate host loop over the lidarpose C API, as an F Prime / cFS-style rate group
 * runs it (capi/README.md, "Integration guide"):
 *
 *   fixed_rate MODEL SEQUENCE_DIR RATE_HZ DEADLINE_MS
 *
 * SEQUENCE_DIR is a KITTI-layout sequence (velodyne/NNNNNN.bin: float32 x, y, z, intensity;
 * times.txt: seconds). At init the program asks the library what arena the model needs,
 * reserves exactly that (so the budget is proven by lidarpose_new, not found out in flight)
 * and preallocates its one scan buffer. Then, on a CLOCK_MONOTONIC schedule at RATE_HZ, each
 * cycle reads the next scan, calls lidarpose_push_scan, checks the step against its
 * deadline, and turns the status and the health word into one telemetry line and, where they
 * call for it, an event:
 *
 *   TLM k status flags trusted refined residual_m inliers min_eig step_us arena_high_water
 *   EVT k WARNING_HI|WARNING_LO text
 *
 * Exit status: 0 when every cycle ran (deadline misses are events, not failures: a host
 * decides what a miss means), 1 on an init failure or a status that ends the run.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lidarpose.h"

#define MAX_POINTS 131072u
#define MAX_FRAMES 100000

static uint64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

static void sleep_until(uint64_t t_ns) {
    struct timespec ts = {(time_t)(t_ns / 1000000000ull), (long)(t_ns % 1000000000ull)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
    }
}

/* Reads scan k into the preallocated xyz (MAX_POINTS points); returns the count, or 0. */
static size_t read_scan(const char *dir, int k, float *xyz) {
    char path[4096];
    snprintf(path, sizeof path, "%s/velodyne/%06d.bin", dir, k);
    FILE *f = fopen(path, "rb");
    if (!f) {
        return 0;
    }
    size_t n = 0;
    float rec[4];
    while (n < MAX_POINTS && fread(rec, sizeof rec, 1, f) == 1) {
        memcpy(&xyz[3 * n], rec, 3 * sizeof(float));
        n++;
    }
    fclose(f);
    return n;
}

static int read_times(const char *dir, uint64_t *t_ns, int max) {
    char path[4096];
    snprintf(path, sizeof path, "%s/times.txt", dir);
    FILE *f = fopen(path, "r");
    if (!f) {
        return 0;
    }
    int n = 0;
    double s;
    while (n < max && fscanf(f, "%lf", &s) == 1) {
        t_ns[n++] = (uint64_t)(s * 1e9 + 0.5);
    }
    fclose(f);
    return n;
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: %s MODEL SEQUENCE_DIR RATE_HZ DEADLINE_MS\n", argv[0]);
        return 2;
    }
    const char *model = argv[1], *dir = argv[2];
    double rate_hz = atof(argv[3]), deadline_ms = atof(argv[4]);
    if (!(rate_hz > 0.0 && deadline_ms > 0.0)) {
        fprintf(stderr, "RATE_HZ and DEADLINE_MS must be positive\n");
        return 2;
    }

    /* ---- init: everything allocated and proven here ---- */
    static uint64_t stamps[MAX_FRAMES];
    int frames = read_times(dir, stamps, MAX_FRAMES);
    float *xyz = malloc(3 * sizeof(float) * MAX_POINTS);
    if (frames == 0 || !xyz) {
        fprintf(stderr, "no sequence in %s\n", dir);
        return 1;
    }
    lidarpose_config cfg;
    lidarpose_config_default(LIDARPOSE_SENSOR_FLASH_LUNAR, &cfg);
    cfg.max_points = MAX_POINTS;
    uint64_t need = 0;
    if (lidarpose_arena_bytes_needed(model, &cfg, &need) != LIDARPOSE_STATUS_OK) {
        fprintf(stderr, "arena_bytes_needed: %s\n", lidarpose_last_error());
        return 1;
    }
    cfg.arena_bytes = need;
    uint64_t t0 = now_ns();
    lidarpose *lp = NULL;
    lidarpose_status s = lidarpose_new(model, &cfg, &lp);
    uint64_t init_ns = now_ns() - t0;
    if (s != LIDARPOSE_STATUS_OK) {
        fprintf(stderr, "lidarpose_new: %s: %s\n", lidarpose_status_str(s), lidarpose_last_error());
        return 1;
    }
    printf("init %.3f s, arena %llu bytes\n", init_ns / 1e9, (unsigned long long)need);

    /* ---- the rate group ---- */
    const uint64_t period_ns = (uint64_t)(1e9 / rate_hz);
    const uint64_t deadline_ns = (uint64_t)(deadline_ms * 1e6);
    uint64_t next = now_ns() + period_ns, worst_ns = 0;
    int misses = 0, untrusted = 0, refused = 0, rc = 0;
    for (int k = 0; k < frames; k++) {
        sleep_until(next);
        next += period_ns;
        size_t n = read_scan(dir, k, xyz);
        uint64_t start = now_ns();
        lidarpose_estimate est;
        s = lidarpose_push_scan(lp, xyz, n, stamps[k], &est);
        uint64_t step_ns = now_ns() - start;
        worst_ns = step_ns > worst_ns ? step_ns : worst_ns;
        if (step_ns > deadline_ns) {
            misses++;
            printf("EVT %d WARNING_LO step %.3f ms over its %.3f ms deadline\n", k, step_ns / 1e6,
                   deadline_ms);
        }
        switch (s) {
        case LIDARPOSE_STATUS_OK:
            break;
        /* The scan was refused and nothing changed: skip it, the next good one carries on. */
        case LIDARPOSE_STATUS_EMPTY_SCAN:
        case LIDARPOSE_STATUS_NO_VALID_POINTS:
        case LIDARPOSE_STATUS_SCAN_TOO_LARGE:
        case LIDARPOSE_STATUS_TIME_BACKWARDS:
        case LIDARPOSE_STATUS_DEGENERATE_SCALE:
        case LIDARPOSE_STATUS_NON_FINITE:
        case LIDARPOSE_STATUS_RANK_DEFICIENT:
        case LIDARPOSE_STATUS_INFERENCE:
            refused++;
            printf("EVT %d WARNING_LO scan refused: %s\n", k, lidarpose_last_error());
            continue;
        /* A clock jump or an exhausted arena: start a new sequence, the stream goes on. */
        case LIDARPOSE_STATUS_TIME_JUMP:
        case LIDARPOSE_STATUS_ARENA_EXHAUSTED:
            refused++;
            printf("EVT %d WARNING_HI %s: reset\n", k, lidarpose_last_error());
            lidarpose_reset(lp);
            continue;
        /* Anything else is a fault of the handle: stop using it. */
        default:
            printf("EVT %d WARNING_HI %s: %s\n", k, lidarpose_status_str(s), lidarpose_last_error());
            rc = 1;
            break;
        }
        if (rc) {
            break;
        }
        const lidarpose_health *h = &est.health;
        int trusted = (h->flags & LIDARPOSE_HEALTH_UNTRUSTED) == 0;
        int refined = (h->flags & LIDARPOSE_HEALTH_REFINED) != 0;
        untrusted += !trusted;
        printf("TLM %d %u 0x%04x %d %d %.4f %.3f %.3g %llu %llu\n", k, (unsigned)s, (unsigned)h->flags,
               trusted, refined, h->refine_residual_m, h->refine_inlier_fraction,
               h->refine_min_eigenvalue, (unsigned long long)(step_ns / 1000),
               (unsigned long long)h->arena_high_water);
        if (!trusted && !(h->flags & LIDARPOSE_HEALTH_RESET)) {
            printf("EVT %d WARNING_HI estimate untrusted (flags 0x%04x): use the other source\n", k,
                   (unsigned)h->flags);
        }
    }
    lidarpose_arena_stats a;
    if (lidarpose_handle_arena(lp, &a) == LIDARPOSE_STATUS_OK) {
        printf("arena: capacity %llu, high-water %llu, overflows %llu\n",
               (unsigned long long)a.capacity, (unsigned long long)a.high_water,
               (unsigned long long)a.overflows);
    }
    lidarpose_free(lp);
    free(xyz);
    printf("cycles %d, refused %d, untrusted %d, deadline misses %d, worst step %.3f ms\n", frames,
           refused, untrusted, misses, worst_ns / 1e6);
    return rc;
}
