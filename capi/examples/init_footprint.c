/*
 * Init time and memory of the C library (issue #18, target 4): lidarpose_new with the flash
 * profile's defaults, then five scans, printing the process's peak and current resident set
 * (/proc/self/status: VmHWM, VmRSS, RssAnon, RssFile) after each phase, and how long
 * lidarpose_new took. Linux only.
 *
 *   init_footprint MODEL SEQUENCE_DIR
 *
 * SEQUENCE_DIR is a KITTI-layout sequence (velodyne/NNNNNN.bin; at least five scans, 10 Hz
 * stamps are assumed). The figures of models/MODEL_CARD.md ("Speed and footprint") come from
 * this program linked against the stripped shared library:
 *
 *   strip -o /tmp/so/liblidarpose.so target/release/liblidarpose.so
 *   gcc -O2 -Iinclude capi/examples/init_footprint.c -Ltarget/release -llidarpose -o /tmp/init_footprint
 *   LD_LIBRARY_PATH=/tmp/so /tmp/init_footprint models/flight.onnx out/sim6
 *
 * (out/sim6: the first six scans of `lidarpose simulate --out out/sim_rss --no-mcap`.)
 */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lidarpose.h"

#define MAX_POINTS 131072u
#define SCANS 5

static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

/* One line: the phase and the four figures, kB. */
static void memory(const char *phase) {
    FILE *f = fopen("/proc/self/status", "r");
    if (!f) {
        return;
    }
    char line[256];
    printf("%-10s", phase);
    while (fgets(line, sizeof line, f)) {
        if (!strncmp(line, "VmHWM", 5) || !strncmp(line, "VmRSS", 5) || !strncmp(line, "RssAnon", 7) ||
            !strncmp(line, "RssFile", 7)) {
            unsigned long kb = 0;
            char name[32];
            if (sscanf(line, "%31[^:]: %lu", name, &kb) == 2) {
                printf(" %s %lu kB", name, kb);
            }
        }
    }
    printf("\n");
    fclose(f);
}

/* Scan k of dir as x, y, z into xyz (at most MAX_POINTS); the point count, 0 if unreadable. */
static size_t read_scan(const char *dir, int k, float *xyz) {
    char path[4096];
    snprintf(path, sizeof path, "%s/velodyne/%06d.bin", dir, k);
    FILE *f = fopen(path, "rb");
    if (!f) {
        return 0;
    }
    float rec[4];
    size_t n = 0;
    while (n < MAX_POINTS && fread(rec, sizeof rec, 1, f) == 1) {
        memcpy(&xyz[3 * n], rec, 3 * sizeof(float));
        n++;
    }
    fclose(f);
    return n;
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s MODEL SEQUENCE_DIR\n", argv[0]);
        return 2;
    }
    memory("start");
    lidarpose_config cfg;
    lidarpose_config_default(LIDARPOSE_SENSOR_FLASH_LUNAR, &cfg);
    lidarpose *lp = NULL;
    double t0 = now_s();
    lidarpose_status s = lidarpose_new(argv[1], &cfg, &lp);
    double init_s = now_s() - t0;
    if (s != LIDARPOSE_STATUS_OK) {
        fprintf(stderr, "lidarpose_new: %s: %s\n", lidarpose_status_str(s), lidarpose_last_error());
        return 1;
    }
    printf("lidarpose_new %.3f s\n", init_s);
    memory("new");
    float *xyz = malloc((size_t)MAX_POINTS * 3 * sizeof(float));
    if (!xyz) {
        lidarpose_free(lp);
        return 1;
    }
    int ok = 1;
    for (int k = 0; k < SCANS && ok; k++) {
        size_t n = read_scan(argv[2], k, xyz);
        lidarpose_estimate est;
        s = lidarpose_push_scan(lp, xyz, n, (uint64_t)k * 100000000ull, &est);
        if (s != LIDARPOSE_STATUS_OK) {
            fprintf(stderr, "scan %d: %s: %s\n", k, lidarpose_status_str(s), lidarpose_last_error());
            ok = 0;
        }
    }
    if (ok) {
        memory("frames");
    }
    free(xyz);
    lidarpose_free(lp);
    return ok ? 0 : 1;
}
