/* The FMU state that fmi2GetFMUstate copies, and its serialised form (fmi2.c; the
 * sanitizer harness corrupts it field by field). */
#ifndef CPBO_STATE_H
#define CPBO_STATE_H

#include <stddef.h>
#include <stdint.h>

#include "physics.h"
#include "variables.h"

enum { MODE_INSTANTIATED, MODE_INIT, MODE_STEP, MODE_TERMINATED, MODE_ERROR };

#define STATE_MAGIC 0x43504230u /* "CPB0" */

typedef struct {
    unsigned magic;
    unsigned nr, nb;
    int mode;
    double r[NR];
    int b[NB];
    double startTime;
    Params p; /* derived from the parameters at the end of initialisation */
    State s;
} Saved;

/* Serialised form: the bytes of a Saved, then a 64-bit FNV-1a checksum of the model GUID
 * and those bytes (so a state written by another build of the FMU does not match either). */
#define SERIALIZED_STATE_SIZE (sizeof(Saved) + sizeof(uint64_t))

static inline uint64_t state_checksum(const void *bytes, size_t n) {
    const unsigned char *g = (const unsigned char *)MODEL_GUID, *p = (const unsigned char *)bytes;
    uint64_t h = 14695981039346656037ull;
    for (; *g; g++) h = (h ^ *g) * 1099511628211ull;
    for (size_t i = 0; i < n; i++) h = (h ^ p[i]) * 1099511628211ull;
    return h;
}

#endif
