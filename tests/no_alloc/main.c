/* Links the no_std static library into a C program and runs the frame path. */
#include <stdint.h>
#include <stdio.h>
#include <stddef.h>

int64_t lp_noalloc_run(const float *xyz, size_t n, size_t n_scans, float *storage,
                       float *refine_storage);

#define N 256
#define SCANS 3
static float xyz[SCANS * N * 3];
static float storage[2 * 3 * 128 * 32];
static float refine_storage[2 * 6 * 128 * 128];

int main(void) {
    for (int k = 0; k < SCANS; k++)
        for (int i = 0; i < N; i++) {
            float *p = &xyz[(k * N + i) * 3];
            p[0] = (float)(i % 16) * 0.1f - 0.8f;
            p[1] = (float)(i / 16) * 0.05f - 0.4f + 0.01f * (float)k;
            p[2] = 1.0f;
        }
    int64_t occupied = lp_noalloc_run(xyz, N, SCANS, storage, refine_storage);
    printf("occupied pixels in the last frame: %lld\n", (long long)occupied);
    return occupied > 0 ? 0 : 1;
}
