/*
 * karman from C99: create a simulation, ramp the inflow up, step, read drag and lift, free.
 *
 *   gcc -std=c99 -I../../include main.c -L../../target/release -lkarman -lm \
 *       -Wl,-rpath,$PWD/../../target/release -o karman_c_example
 *   ./karman_c_example ../../fmu/resources/small.toml
 *
 * Without an argument the default scene (seed-single, ~30,000 particles) is used.
 */
#include "karman.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

/* Print the reason and give up on a failed call. */
static void check(KarmanStatus status, const char *what)
{
    if (status != KARMAN_OK) {
        fprintf(stderr, "%s failed (status %d): %s\n", what, (int)status,
                karman_last_error_message());
        exit(EXIT_FAILURE);
    }
}

int main(int argc, char **argv)
{
    KarmanSimulation *sim = NULL;
    KarmanStatus status;
    const double dt = 0.01;      /* communication step (s) */
    const double t_ramp = 0.2;   /* the inflow rises from 0 to 1 over t_ramp (s) */
    const int steps = 30;
    double t = 0.0, cd = 0.0, cl = 0.0, fx = 0.0, fy = 0.0;
    size_t particles = 0;
    int i;

    printf("karman %s (C ABI %d.%d)\n", karman_version(), KARMAN_VERSION_MAJOR,
           KARMAN_VERSION_MINOR);
    if (argc > 1)
        status = karman_create_from_file(argv[1], &sim);
    else
        status = karman_create(NULL, &sim); /* NULL: the default scene */
    check(status, "karman_create");
    check(karman_get_particle_count(sim, &particles), "karman_get_particle_count");
    printf("%zu fluid particles\n", particles);

    /* A rejected argument leaves the simulation unchanged and says why. */
    status = karman_step(sim, -1.0);
    if (status != KARMAN_INVALID_ARGUMENT) {
        fprintf(stderr, "a negative step was not rejected\n");
        return EXIT_FAILURE;
    }
    printf("rejected as expected: %s\n", karman_last_error_message());

    for (i = 0; i < steps; ++i) {
        double s = t < t_ramp ? t / t_ramp : 1.0;
        check(karman_set_inflow(sim, s * 1.0, 0.0), "karman_set_inflow");
        status = karman_step(sim, dt);
        if (status == KARMAN_UNSTABLE) {
            /* The state is as before the call: a master could retry with a smaller step. */
            fprintf(stderr, "unstable: %s\n", karman_last_error_message());
            break;
        }
        check(status, "karman_step");
        check(karman_get_time(sim, &t), "karman_get_time");
        check(karman_get_force(sim, &fx, &fy), "karman_get_force");
        check(karman_get_coefficients(sim, &cd, &cl), "karman_get_coefficients");
        if (!isfinite(cd) || !isfinite(cl)) {
            fprintf(stderr, "non-finite coefficients at t = %g\n", t);
            return EXIT_FAILURE;
        }
        if (i % 5 == 4)
            printf("t = %.3f  Fx = %+.5f  Fy = %+.5f  Cd = %+.4f  Cl = %+.4f\n", t, fx, fy, cd, cl);
    }
    karman_free(sim);
    printf("C example finished at t = %.3f\n", t);
    return EXIT_SUCCESS;
}
