/* Test harness: drives the FMU's C functions directly (no Python), for runs under
 * AddressSanitizer / UndefinedBehaviorSanitizer. Usage: harness RESOURCES_DIR DAYS
 *
 * Runs DAYS days at 900 s from day 35 with the valve override switching every step, sets NaN
 * and out-of-range inputs (expects fmi2Error / fmi2Warning), saves, serialises, restores and
 * re-runs a day (expects identical results), resets and frees. Exit status 0 on success. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "variables.h"

static int n_errors_logged = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)name;
    (void)category;
    va_list ap;
    va_start(ap, message);
    if (status >= fmi2Error) n_errors_logged++;
    (void)ap;
    va_end(ap);
}

#define CHECK(cond, msg)                                                                     \
    do {                                                                                     \
        if (!(cond)) {                                                                       \
            fprintf(stderr, "harness: %s (line %d)\n", msg, __LINE__);                       \
            return 1;                                                                        \
        }                                                                                    \
    } while (0)

static int run_day(fmi2Component c, double *t, double out[96]) {
    fmi2ValueReference vu = R_oveValRad_u, va = B_oveValRad_activate, vy = R_reaTZon_y;
    for (int k = 0; k < 96; k++) {
        fmi2Real u = (k % 7) / 6.0;
        fmi2Boolean on = (k % 3) != 0;
        if (fmi2SetReal(c, &vu, 1, &u) != fmi2OK) return 1;
        if (fmi2SetBoolean(c, &va, 1, &on) != fmi2OK) return 1;
        if (fmi2DoStep(c, *t, 900.0, fmi2True) != fmi2OK) return 1;
        *t += 900.0;
        if (fmi2GetReal(c, &vy, 1, &out[k]) != fmi2OK) return 1;
    }
    return 0;
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s RESOURCES_DIR DAYS\n", argv[0]);
        return 2;
    }
    int days = atoi(argv[2]);
    char uri[4200];
    snprintf(uri, sizeof(uri), "file://%s", argv[1]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("harness", fmi2CoSimulation, MODEL_GUID, uri, &cb,
                                      fmi2False, fmi2False);
    CHECK(c != NULL, "instantiate failed");
    CHECK(fmi2Instantiate("bad", fmi2CoSimulation, "{wrong}", uri, &cb, fmi2False, fmi2False) ==
              NULL, "a wrong GUID was accepted");
    double t = 35.0 * 86400.0;
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, t, fmi2False, 0.0) == fmi2OK, "setup");
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK, "enter init");
    CHECK(fmi2ExitInitializationMode(c) == fmi2OK, "exit init");

    /* bad inputs */
    fmi2ValueReference vu = R_oveValRad_u, vy = R_reaTZon_y;
    fmi2Real nan_ = NAN, big = 5.0, got = -1.0;
    CHECK(fmi2SetReal(c, &vu, 1, &nan_) == fmi2Error, "NaN not rejected");
    CHECK(fmi2SetReal(c, &vu, 1, &big) == fmi2Warning, "out-of-range not flagged");
    CHECK(fmi2GetReal(c, &vu, 1, &got) == fmi2OK && got == 1.0, "out-of-range not clamped");
    CHECK(fmi2SetReal(c, &vy, 1, &big) == fmi2Error, "an output could be set");
    fmi2ValueReference bad = NR + 7;
    CHECK(fmi2GetReal(c, &bad, 1, &got) == fmi2Error, "bad value reference accepted");
    CHECK(fmi2DoStep(c, t, -1.0, fmi2True) == fmi2Error, "negative step accepted");
    CHECK(fmi2DoStep(c, t + 5.0, 900.0, fmi2True) == fmi2Error, "wrong time accepted");

    /* the run, with a state saved after the first day */
    double a[96], b[96];
    fmi2FMUstate st = NULL;
    for (int d = 0; d < days; d++) {
        CHECK(run_day(c, &t, a) == 0, "step failed");
        for (int k = 0; k < 96; k++) CHECK(isfinite(a[k]), "non-finite output");
        if (d == 0) CHECK(fmi2GetFMUstate(c, &st) == fmi2OK, "get state");
    }
    /* restore the state of day 1, via serialisation, and re-run a day twice */
    size_t size = 0;
    CHECK(fmi2SerializedFMUstateSize(c, st, &size) == fmi2OK && size > 0, "state size");
    fmi2Byte *bytes = (fmi2Byte *)malloc(size);
    CHECK(fmi2SerializeFMUstate(c, st, bytes, size) == fmi2OK, "serialise");
    fmi2FMUstate st2 = NULL;
    CHECK(fmi2DeSerializeFMUstate(c, bytes, size, &st2) == fmi2OK, "deserialise");
    CHECK(fmi2DeSerializeFMUstate(c, bytes, size - 1, &st2) == fmi2Error, "short state taken");
    free(bytes);
    double t1 = 36.0 * 86400.0;
    t = t1;
    CHECK(fmi2SetFMUstate(c, st2) == fmi2OK, "set state");
    CHECK(run_day(c, &t, a) == 0, "re-run 1");
    t = t1;
    CHECK(fmi2SetFMUstate(c, st) == fmi2OK, "set state 2");
    CHECK(run_day(c, &t, b) == 0, "re-run 2");
    CHECK(memcmp(a, b, sizeof(a)) == 0, "restored runs differ");
    fmi2FreeFMUstate(c, &st);
    fmi2FreeFMUstate(c, &st2);

    /* reset and run again from the start */
    CHECK(fmi2Reset(c) == fmi2OK, "reset");
    t = 35.0 * 86400.0;
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, t, fmi2False, 0.0) == fmi2OK, "setup 2");
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK, "enter init 2");
    CHECK(fmi2ExitInitializationMode(c) == fmi2OK, "exit init 2");
    CHECK(run_day(c, &t, a) == 0, "step after reset");
    CHECK(fmi2Terminate(c) == fmi2OK, "terminate");
    fmi2FreeInstance(c);
    printf("harness: %d days OK, %d errors logged as expected\n", days, n_errors_logged);
    return 0;
}
