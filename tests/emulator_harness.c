/* Test harness: drives the FMU's C functions directly (no Python), for runs under
 * AddressSanitizer / UndefinedBehaviorSanitizer.
 *
 *   harness RESOURCES_DIR DAYS
 *     Runs DAYS days at 900 s from day 35 with the valve override switching every step, sets
 *     NaN and out-of-range inputs (expects fmi2Error / fmi2Warning), saves, serialises,
 *     restores and re-runs a day (expects identical results), resets and frees.
 *
 *   harness fuzz RESOURCES_DIR SEED MIN_ITERATIONS SECONDS
 *     Feeds random mutations of the resource CSVs (weather.csv, occupancy.csv, cut to their
 *     first rows) and of a serialised FMU state to the FMU: at least MIN_ITERATIONS of each,
 *     then more until SECONDS have passed. Iteration i of a seed is always the same mutation.
 *     Each mutation must be accepted (the instance then steps with finite outputs, or stops
 *     with fmi2Error) or refused with fmi2Error and a logged message. Before the random ones,
 *     targeted corruptions of every kind of field of a state (with a valid checksum) must be
 *     refused. The inputs being tried are written to a work folder (printed first), so the
 *     input of a crash is left there.
 *
 * Exit status 0 on success; the sanitizers abort with their own status on any report. */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"
#include "state.h"
#include "variables.h"

static int n_errors_logged = 0;
static char last_error[8192];

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)name;
    (void)category;
    if (status < fmi2Error) return;
    va_list ap;
    va_start(ap, message);
    vsnprintf(last_error, sizeof(last_error), message, ap);
    va_end(ap);
    n_errors_logged++;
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

static int run_standard(const char *resources, int days) {
    char uri[4200];
    snprintf(uri, sizeof(uri), "file://%s", resources);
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

/* ---------------------------------------------------------------------------------------
 * fuzzing
 * ------------------------------------------------------------------------------------- */
#define FAIL(...)                                                                            \
    do {                                                                                     \
        fprintf(stderr, "harness fuzz: iteration %ld: ", iter);                              \
        fprintf(stderr, __VA_ARGS__);                                                        \
        fprintf(stderr, "\n");                                                               \
        return 1;                                                                            \
    } while (0)

static uint64_t rng_state;
static uint64_t rnd(void) { /* splitmix64 */
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}
static size_t below(size_t n) { return n ? (size_t)(rnd() % n) : 0; }

typedef struct {
    unsigned char *p;
    size_t n, cap;
} Buf;

static void buf_reserve(Buf *b, size_t n) {
    if (n <= b->cap) return;
    size_t cap = b->cap ? b->cap : 256;
    while (cap < n) cap *= 2;
    unsigned char *q = (unsigned char *)realloc(b->p, cap);
    if (!q) {
        fprintf(stderr, "harness: out of memory\n");
        exit(3);
    }
    b->p = q;
    b->cap = cap;
}
static void buf_set(Buf *b, const unsigned char *p, size_t n) {
    buf_reserve(b, n);
    if (n) memcpy(b->p, p, n);
    b->n = n;
}
static void buf_insert(Buf *b, size_t at, const void *p, size_t n) {
    if (at > b->n) at = b->n;
    buf_reserve(b, b->n + n);
    memmove(b->p + at + n, b->p + at, b->n - at);
    memcpy(b->p + at, p, n);
    b->n += n;
}
static void buf_delete(Buf *b, size_t at, size_t n) {
    if (at >= b->n) return;
    if (n > b->n - at) n = b->n - at;
    memmove(b->p + at, b->p + at + n, b->n - at - n);
    b->n -= n;
}

static int is_eol(unsigned char ch) { return ch == '\n' || ch == '\r'; }
/* Start of the line containing position at, and the position after its terminator. */
static size_t line_start(const Buf *b, size_t at) {
    while (at > 0 && !is_eol(b->p[at - 1])) at--;
    return at;
}
static size_t line_next(const Buf *b, size_t at) {
    while (at < b->n && !is_eol(b->p[at])) at++;
    if (at < b->n && b->p[at] == '\r' && at + 1 < b->n && b->p[at + 1] == '\n') return at + 2;
    return at < b->n ? at + 1 : at;
}

static const char CSV_CHARS[] = "\r\n,.-+eE0123456789 \t\"naifNAIFx;";
static const char *const NUMBERS[] = {
    "nan", "inf", "-inf", "1e400", "-1e400", "1e-400", "0x1p3", "", " ", "9999", "-1",
    "1e308", "-0", "+.5", "5.", ".", "-", "e5", "1,5", "280.15\r", "0000000000000000000000000000"
    "00000000000000000000000000000000000000000001", "3.4e38", "1e6", "-99999", "280,15"};

/* One random change to a CSV file. */
static void mutate_csv(Buf *b) {
    unsigned char ch;
    size_t at = below(b->n + 1), k;
    switch (below(13)) {
    case 0: /* flip a bit */
        if (b->n) b->p[below(b->n)] ^= (unsigned char)(1u << below(8));
        break;
    case 1: /* overwrite a byte with a character that matters to the reader */
        if (b->n) b->p[below(b->n)] = (unsigned char)CSV_CHARS[below(sizeof(CSV_CHARS) - 1)];
        break;
    case 2: /* insert a few such characters, or a NUL, a BOM or a non-UTF-8 byte */
        k = 1 + below(8);
        for (size_t i = 0; i < k; i++) {
            size_t w = below(sizeof(CSV_CHARS) + 2);
            ch = w < sizeof(CSV_CHARS) - 1 ? (unsigned char)CSV_CHARS[w] : (w % 2 ? 0 : 0xff);
            buf_insert(b, at + i, &ch, 1);
        }
        if (below(4) == 0) buf_insert(b, at, "\xef\xbb\xbf", 3);
        break;
    case 3: /* delete a range */
        buf_delete(b, at, 1 + below(64));
        break;
    case 4: { /* duplicate a range elsewhere */
        size_t n = 1 + below(200);
        if (at + n > b->n) n = b->n - at;
        unsigned char *tmp = (unsigned char *)malloc(n + 1);
        memcpy(tmp, b->p + at, n);
        buf_insert(b, below(b->n + 1), tmp, n);
        free(tmp);
        break;
    }
    case 5: /* truncate */
        b->n = at;
        break;
    case 6: { /* convert every LF to CR, to CRLF, or to a random one of LF, CR, CRLF */
        int how = (int)below(3);
        Buf o = {NULL, 0, 0};
        buf_reserve(&o, 2 * b->n + 1);
        for (size_t i = 0; i < b->n; i++) {
            int w = how < 2 ? how : (int)below(3);
            if (b->p[i] != '\n') o.p[o.n++] = b->p[i];
            else if (w == 0) o.p[o.n++] = '\r';
            else if (w == 1) o.p[o.n++] = '\r', o.p[o.n++] = '\n';
            else o.p[o.n++] = '\n';
        }
        free(b->p);
        *b = o;
        break;
    }
    case 7: /* a byte-order mark at the start */
        buf_insert(b, 0, "\xef\xbb\xbf", 3);
        break;
    case 8: { /* blank lines */
        static const char *const blanks[] = {"\n", "\r\n", "\r", " \t\n", "\n\n\n"};
        const char *s = blanks[below(5)];
        buf_insert(b, line_start(b, at), s, strlen(s));
        break;
    }
    case 9: { /* replace a field by an odd number */
        size_t s0 = at, e0 = at;
        while (s0 > 0 && b->p[s0 - 1] != ',' && !is_eol(b->p[s0 - 1])) s0--;
        while (e0 < b->n && b->p[e0] != ',' && !is_eol(b->p[e0])) e0++;
        const char *num = NUMBERS[below(sizeof(NUMBERS) / sizeof(NUMBERS[0]))];
        buf_delete(b, s0, e0 - s0);
        buf_insert(b, s0, num, strlen(num));
        break;
    }
    case 10: { /* move a line elsewhere (times out of order) or duplicate it */
        size_t s0 = line_start(b, at), e0 = line_next(b, at), n = e0 - s0;
        unsigned char *tmp = (unsigned char *)malloc(n + 1);
        memcpy(tmp, b->p + s0, n);
        if (below(2)) buf_delete(b, s0, n);
        buf_insert(b, line_start(b, below(b->n + 1)), tmp, n);
        free(tmp);
        break;
    }
    case 11: /* no final line ending */
        while (b->n && is_eol(b->p[b->n - 1])) b->n--;
        break;
    default: { /* add or drop a field of one line */
        size_t e0 = line_next(b, at);
        while (e0 > 0 && e0 <= b->n && e0 > line_start(b, at) && is_eol(b->p[e0 - 1])) e0--;
        if (below(2)) buf_insert(b, e0, ",1.0", 4);
        else {
            size_t s0 = e0;
            while (s0 > 0 && b->p[s0 - 1] != ',' && !is_eol(b->p[s0 - 1])) s0--;
            if (s0 > 0 && b->p[s0 - 1] == ',') buf_delete(b, s0 - 1, e0 - s0 + 1);
        }
        break;
    }
    }
}

static int read_file(const char *path, Buf *b) {
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    b->n = 0;
    unsigned char chunk[65536];
    size_t got;
    while ((got = fread(chunk, 1, sizeof(chunk), f)) > 0) buf_insert(b, b->n, chunk, got);
    fclose(f);
    return 0;
}
static int write_file(const char *path, const Buf *b) {
    FILE *f = fopen(path, "wb");
    if (!f) return -1;
    size_t put = b->n ? fwrite(b->p, 1, b->n, f) : 0;
    return (fclose(f) == 0 && put == b->n) ? 0 : -1;
}
/* The first nline lines of b. */
static void keep_lines(Buf *b, size_t nline) {
    size_t at = 0;
    for (size_t i = 0; i < nline && at < b->n; i++) at = line_next(b, at);
    b->n = at;
}

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

typedef struct {
    long tried, accepted, refused, step_errors;
} Counts;

static const char *const RES_FILES[2] = {"weather.csv", "occupancy.csv"};
#define FUZZ_T0 7200.0 /* within the rows kept of both tables */

/* Steps an initialised instance from its current time: each step is fmi2OK with finite
 * outputs or fmi2Error with a logged message (then the instance is done). */
static int step_some(fmi2Component c, int n, long iter, Counts *k) {
    fmi2Real t;
    if (fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t) != fmi2OK) FAIL("no time");
    fmi2ValueReference vy = R_reaTZon_y, vq = R_reaQHea_y;
    for (int i = 0; i < n; i++) {
        int before = n_errors_logged;
        fmi2Status st = fmi2DoStep(c, t, 900.0, fmi2True);
        if (st == fmi2Error) {
            if (n_errors_logged == before) FAIL("fmi2DoStep failed without a message");
            k->step_errors++;
            if (getenv("HARNESS_VERBOSE")) fprintf(stderr, "step error: %s\n", last_error);
            return 0;
        }
        if (st != fmi2OK) FAIL("fmi2DoStep returned status %d", (int)st);
        t += 900.0;
        fmi2Real y[2];
        if (fmi2GetReal(c, &vy, 1, &y[0]) != fmi2OK || fmi2GetReal(c, &vq, 1, &y[1]) != fmi2OK)
            FAIL("fmi2GetReal failed");
        if (!isfinite(y[0]) || !isfinite(y[1])) FAIL("non-finite output after fmi2OK");
    }
    return 0;
}

/* One mutated resource CSV: accepted (and run) or refused with a message. */
static int fuzz_csv(const char *work, Buf seeds[2], long iter, Counts *k) {
    int which = (int)below(2);
    Buf b = {NULL, 0, 0};
    buf_set(&b, seeds[which].p, seeds[which].n);
    int n = 1 + (int)below(4);
    for (int i = 0; i < n; i++) mutate_csv(&b);
    char path[4200], uri[4200];
    for (int f = 0; f < 2; f++) {
        snprintf(path, sizeof(path), "%s/%s", work, RES_FILES[f]);
        if (write_file(path, f == which ? &b : &seeds[f]) != 0) FAIL("cannot write %s", path);
    }
    free(b.p);
    snprintf(uri, sizeof(uri), "file://%s", work);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    int before = n_errors_logged;
    last_error[0] = '\0';
    k->tried++;
    fmi2Component c = fmi2Instantiate("fuzz", fmi2CoSimulation, MODEL_GUID, uri, &cb,
                                      fmi2False, fmi2False);
    if (!c) {
        if (n_errors_logged == before || !last_error[0])
            FAIL("a mutated %s was refused without a message", RES_FILES[which]);
        k->refused++;
        return 0;
    }
    if (fmi2SetupExperiment(c, fmi2False, 0.0, FUZZ_T0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK)
        FAIL("setup of an accepted %s failed", RES_FILES[which]);
    fmi2Status st = fmi2ExitInitializationMode(c);
    if (st == fmi2Error && n_errors_logged > before) {
        k->refused++;
    } else if (st == fmi2OK) {
        k->accepted++;
        if (step_some(c, 3, iter, k) != 0) return 1;
    } else {
        FAIL("fmi2ExitInitializationMode returned %d", (int)st);
    }
    fmi2FreeInstance(c);
    return 0;
}

/* A serialised state of the reference run with a value written at offset off. */
static void put(fmi2Byte *bytes, size_t off, const void *v, size_t n) {
    if (off + n <= sizeof(Saved)) memcpy(bytes + off, v, n);
}
static void fix_checksum(fmi2Byte *bytes) {
    uint64_t sum = state_checksum(bytes, sizeof(Saved));
    memcpy(bytes + sizeof(Saved), &sum, sizeof(sum));
}

static const double ODD_DOUBLES[] = {NAN, INFINITY, -INFINITY, 1e308, -1e308, 0.0, -0.0,
                                     5e-324, 1e6, -300.0, 2000.0, 1.0, -1.0, 4e9};
static const int ODD_INTS[] = {-1, -2147483647 - 1, 2147483647, 0, 1, 2, 4, 5, 7, 12, 100,
                               1 << 20};

static double odd_double(void) {
    return ODD_DOUBLES[below(sizeof(ODD_DOUBLES) / sizeof(ODD_DOUBLES[0]))];
}
static int odd_int(void) { return ODD_INTS[below(sizeof(ODD_INTS) / sizeof(ODD_INTS[0]))]; }

/* Offsets of the fields whose corruption is most dangerous. */
static size_t field_offset(size_t which) {
    static const size_t ints[] = {
        offsetof(Saved, mode), offsetof(Saved, p.cT), offsetof(Saved, p.cHGlo),
        offsetof(Saved, p.cHDir), offsetof(Saved, p.cHDif), offsetof(Saved, p.cRH),
        offsetof(Saved, p.cOcc), offsetof(Saved, p.cGCon), offsetof(Saved, p.cGRad),
        offsetof(Saved, p.constWea), offsetof(Saved, b)};
    size_t ni = sizeof(ints) / sizeof(ints[0]);
    if (which < ni) return ints[which];
    if (which < ni + N_SURF) return offsetof(Saved, p.surf_node) + sizeof(int) * (which - ni);
    return offsetof(Saved, b) + sizeof(int) * below(NB);
}

static int fuzz_state(fmi2Component c, fmi2FMUstate good, const fmi2Byte *ref, size_t size,
                      fmi2Byte *bytes, const char *save_as, long iter, Counts *k) {
    memcpy(bytes, ref, size);
    int n = 1 + (int)below(3);
    for (int i = 0; i < n; i++) {
        switch (below(5)) {
        case 0:
            bytes[below(size)] = (fmi2Byte)rnd();
            break;
        case 1: {
            double v = odd_double();
            put(bytes, 8 * below(sizeof(Saved) / 8), &v, sizeof(v));
            break;
        }
        case 2: {
            int v = odd_int();
            put(bytes, 4 * below(sizeof(Saved) / 4), &v, sizeof(v));
            break;
        }
        case 3: {
            int v = odd_int();
            put(bytes, field_offset(below(11 + N_SURF + 1)), &v, sizeof(v));
            break;
        }
        default: { /* a plausible error in a double of r, startTime, p or s */
            size_t off = offsetof(Saved, r) + 8 * below((sizeof(Saved) - offsetof(Saved, r)) / 8);
            double v;
            memcpy(&v, bytes + off, sizeof(v));
            static const double f[] = {1.001, -1.0, 10.0, 0.0, 1e-9};
            v = below(2) ? v * f[below(5)] : v + 1.0;
            put(bytes, off, &v, sizeof(v));
            break;
        }
        }
    }
    if (below(4) != 0) fix_checksum(bytes); /* mostly: get past the checksum */
    Buf sb = {(unsigned char *)bytes, size, size};
    if (write_file(save_as, &sb) != 0) FAIL("cannot write %s", save_as);
    k->tried++;
    int before = n_errors_logged;
    fmi2FMUstate st = NULL;
    if (fmi2DeSerializeFMUstate(c, bytes, size, &st) != fmi2OK) {
        if (n_errors_logged == before) FAIL("a corrupted state was refused without a message");
        if (st) FAIL("a refused state was allocated");
        k->refused++;
        return 0;
    }
    k->accepted++;
    if (fmi2SetFMUstate(c, st) != fmi2OK) FAIL("an accepted state could not be set");
    fmi2FreeFMUstate(c, &st);
    if (step_some(c, 2, iter, k) != 0) return 1;
    if (fmi2SetFMUstate(c, good) != fmi2OK) FAIL("the reference state could not be set");
    return 0;
}

/* Targeted corruptions of a state with a valid checksum: each must be refused. */
static int state_targets(fmi2Component c, const fmi2Byte *ref, size_t size, fmi2Byte *bytes) {
    long iter = -1;
    struct {
        const char *what;
        size_t off;
        int is_int;
        double dv;
        int iv;
    } T[] = {
        {"mode", offsetof(Saved, mode), 1, 0, 17},
        {"mode", offsetof(Saved, mode), 1, 0, -1},
        {"weather column", offsetof(Saved, p.cT), 1, 0, 1 << 20},
        {"weather column", offsetof(Saved, p.cHGlo), 1, 0, -1},
        {"occupancy column", offsetof(Saved, p.cGRad), 1, 0, 99},
        {"surface node", offsetof(Saved, p.surf_node) + 2 * sizeof(int), 1, 0, NX + 3},
        {"surface node", offsetof(Saved, p.surf_node), 1, 0, -7},
        {"internal step", offsetof(Saved, p.dtMax), 0, 0.0, 0},
        {"internal step", offsetof(Saved, p.dtMax), 0, NAN, 0},
        {"heat capacity", offsetof(Saved, p.C) + 3 * sizeof(double), 0, 0.0, 0},
        {"conductance", offsetof(Saved, p.G_win), 0, 1e30, 0},
        {"Boolean", offsetof(Saved, b) + sizeof(int), 1, 0, 2},
        {"input", offsetof(Saved, r) + sizeof(double) * R_oveValRad_u, 0, 5.0, 0},
        {"parameter", offsetof(Saved, r) + sizeof(double) * R_par_dtMax, 0, 0.0, 0},
        {"output", offsetof(Saved, r) + sizeof(double) * R_reaTZon_y, 0, NAN, 0},
        {"start time", offsetof(Saved, startTime), 0, INFINITY, 0},
        {"time", offsetof(Saved, s.t), 0, NAN, 0},
        {"temperature", offsetof(Saved, s.x) + 4 * sizeof(double), 0, -300.0, 0},
        {"temperature", offsetof(Saved, s.x), 0, 1e300, 0},
        {"valve", offsetof(Saved, s.yVal), 0, 1.5, 0},
        {"CO2", offsetof(Saved, s.co2), 0, -1.0, 0},
        {"integral", offsetof(Saved, s.iPI), 0, INFINITY, 0},
        {"water flow", offsetof(Saved, s.alg.mRad), 0, -1.0, 0},
        {"algebraic", offsetof(Saved, s.alg.QHea), 0, NAN, 0},
    };
    for (size_t i = 0; i < sizeof(T) / sizeof(T[0]); i++) {
        memcpy(bytes, ref, size);
        if (T[i].is_int) memcpy(bytes + T[i].off, &T[i].iv, sizeof(int));
        else memcpy(bytes + T[i].off, &T[i].dv, sizeof(double));
        fix_checksum(bytes);
        fmi2FMUstate st = NULL;
        last_error[0] = '\0';
        if (fmi2DeSerializeFMUstate(c, bytes, size, &st) != fmi2Error || !last_error[0])
            FAIL("a state with a corrupted %s (target %zu) was not refused", T[i].what, i);
    }
    /* a stale checksum, a wrong size; the intact bytes are accepted */
    memcpy(bytes, ref, size);
    bytes[size / 2] ^= 1;
    if (fmi2DeSerializeFMUstate(c, bytes, size, NULL) != fmi2Error) FAIL("NULL state taken");
    fmi2FMUstate st = NULL;
    if (fmi2DeSerializeFMUstate(c, bytes, size, &st) != fmi2Error)
        FAIL("a state with a stale checksum was not refused");
    if (fmi2DeSerializeFMUstate(c, ref, size + 1, &st) != fmi2Error) FAIL("a long state taken");
    if (fmi2DeSerializeFMUstate(c, ref, size, &st) != fmi2OK) FAIL("the intact state refused");
    fmi2FreeFMUstate(c, &st);
    return (int)(sizeof(T) / sizeof(T[0]));
}

static int run_fuzz(const char *resources, uint64_t seed, long min_iter, double seconds) {
    long iter = -1;
    char tmpl[4200], path[4200], uri[4200];
    const char *tmpdir = getenv("TMPDIR");
    snprintf(tmpl, sizeof(tmpl), "%s/cpbo_fuzz_XXXXXX", tmpdir && *tmpdir ? tmpdir : "/tmp");
    const char *work = mkdtemp(tmpl);
    if (!work) FAIL("cannot create a work folder");
    printf("harness fuzz: work folder %s\n", work);
    fflush(stdout);
    /* seeds: the start of the real resources, enough rows to cover FUZZ_T0 + a few steps */
    Buf seeds[2] = {{NULL, 0, 0}, {NULL, 0, 0}};
    const size_t keep[2] = {40, 60};
    for (int f = 0; f < 2; f++) {
        snprintf(path, sizeof(path), "%s/%s", resources, RES_FILES[f]);
        if (read_file(path, &seeds[f]) != 0) FAIL("cannot read %s", path);
        keep_lines(&seeds[f], keep[f]);
    }
    /* the reference instance (full resources) and its serialised state after 6 h */
    snprintf(uri, sizeof(uri), "file://%s", resources);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("ref", fmi2CoSimulation, MODEL_GUID, uri, &cb, fmi2False,
                                      fmi2False);
    if (!c) FAIL("cannot instantiate with %s: %s", resources, last_error);
    double t = 35.0 * 86400.0;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, t, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK)
        FAIL("reference initialisation");
    for (int i = 0; i < 24; i++, t += 900.0)
        if (fmi2DoStep(c, t, 900.0, fmi2True) != fmi2OK) FAIL("reference run");
    fmi2FMUstate good = NULL;
    size_t size = 0;
    if (fmi2GetFMUstate(c, &good) != fmi2OK || fmi2SerializedFMUstateSize(c, good, &size))
        FAIL("get state");
    fmi2Byte *ref = (fmi2Byte *)malloc(size), *bytes = (fmi2Byte *)malloc(size);
    if (fmi2SerializeFMUstate(c, good, ref, size) != fmi2OK) FAIL("serialise");
    int targets = state_targets(c, ref, size, bytes);
    if (targets <= 0) return 1;

    Counts kc = {0, 0, 0, 0}, ks = {0, 0, 0, 0};
    snprintf(path, sizeof(path), "%s/state.bin", work);
    double t_end = now_s() + seconds;
    for (iter = 0; iter < 2 * min_iter || now_s() < t_end; iter++) {
        rng_state = seed * 0x2545f4914f6cdd1dull + (uint64_t)iter;
        rnd();
        if (iter % 2 == 0) {
            if (fuzz_csv(work, seeds, iter, &kc) != 0) return 1;
        } else {
            if (fuzz_state(c, good, ref, size, bytes, path, iter, &ks) != 0) return 1;
        }
    }
    fmi2FreeFMUstate(c, &good);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    free(ref);
    free(bytes);
    for (int f = 0; f < 2; f++) {
        free(seeds[f].p);
        snprintf(path, sizeof(path), "%s/%s", work, RES_FILES[f]);
        unlink(path);
    }
    snprintf(path, sizeof(path), "%s/state.bin", work);
    unlink(path);
    rmdir(work);
    printf("harness fuzz: seed=%llu iterations=%ld csv_tried=%ld csv_accepted=%ld "
           "csv_refused=%ld csv_step_errors=%ld state_tried=%ld state_accepted=%ld "
           "state_refused=%ld state_step_errors=%ld state_targets_refused=%d\n",
           (unsigned long long)seed, iter, kc.tried, kc.accepted, kc.refused, kc.step_errors,
           ks.tried, ks.accepted, ks.refused, ks.step_errors, targets);
    return 0;
}

int main(int argc, char **argv) {
    if (argc == 3) return run_standard(argv[1], atoi(argv[2]));
    if (argc == 6 && strcmp(argv[1], "fuzz") == 0)
        return run_fuzz(argv[2], strtoull(argv[3], NULL, 10), atol(argv[4]), atof(argv[5]));
    fprintf(stderr, "usage: %s RESOURCES_DIR DAYS\n       %s fuzz RESOURCES_DIR SEED "
            "MIN_ITERATIONS SECONDS\n", argv[0], argv[0]);
    return 2;
}
