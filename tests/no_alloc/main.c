/* Links the no_std static library into a C program and runs the frame path. */
#include <stdint.h>
#include <stdio.h>
#include <stddef.h>

int64_t lp_noalloc_run(const float *xyz, size_t n, size_t n_scans, float *storage,
                       float *refine_storage);
int64_t lp_noalloc_rse(const float *xyz, size_t n, size_t n_scans, float *storage,
                       float *align_storage);

#define N 256
#define SCANS 3
static float xyz[SCANS * N * 3];
static float storage[2 * 3 * 128 * 32];
static float refine_storage[2 * 6 * 128 * 128];
/* The flash LiDAR's rse images: one return per pixel of its 128 x 128, 20 x 20 degree grid
 * over ground 100 m away that comes 0.5 m closer each scan. */
#define RSE_N (128 * 128)
static float rse_xyz[SCANS * RSE_N * 3];
static float rse_storage[3 * 3 * 64 * 64 + 6 * 128 * 128];
static float rse_align_storage[11 * 64 * 64];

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
    const float tan_half = 0.17632698f; /* tan 10 degrees */
    for (int k = 0; k < SCANS; k++)
        for (int i = 0; i < RSE_N; i++) {
            float *p = &rse_xyz[(k * RSE_N + i) * 3];
            float x = ((float)(i % 128) + 0.5f - 64.0f) / 64.0f * tan_half;
            float y = ((float)(i / 128) + 0.5f - 64.0f) / 64.0f * tan_half;
            float z = 100.0f - 0.5f * (float)k + 0.3f * (float)((i * 7) % 11);
            p[0] = x * z;
            p[1] = y * z;
            p[2] = z;
        }
    int64_t rse = lp_noalloc_rse(rse_xyz, RSE_N, SCANS, rse_storage, rse_align_storage);
    printf("rse: occupied range pixels in the last frame: %lld\n", (long long)rse);
    return occupied > 0 && rse == 64 * 64 ? 0 : 1;
}
