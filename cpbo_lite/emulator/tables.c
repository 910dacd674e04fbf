/* CSV time tables: reading and interpolation. */
#include "tables.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static char *read_all(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    if (fseek(f, 0, SEEK_END) != 0) { fclose(f); return NULL; }
    long n = ftell(f);
    if (n < 0) { fclose(f); return NULL; }
    rewind(f);
    char *buf = (char *)malloc((size_t)n + 1);
    if (!buf) { fclose(f); return NULL; }
    size_t got = fread(buf, 1, (size_t)n, f);
    fclose(f);
    buf[got] = '\0';
    *len = got;
    return buf;
}

void table_free(Table *t) {
    if (!t) return;
    if (t->names) {
        for (size_t j = 0; j < t->ncol; j++) free(t->names[j]);
    }
    free(t->names);
    free(t->time);
    free(t->data);
    memset(t, 0, sizeof(*t));
}

int table_read(Table *t, const char *path, char *err, size_t errlen) {
    memset(t, 0, sizeof(*t));
    size_t len = 0;
    char *buf = read_all(path, &len);
    if (!buf) {
        snprintf(err, errlen, "cannot read %s: %s", path, strerror(errno));
        return -1;
    }
    /* header */
    char *eol = strchr(buf, '\n');
    if (!eol) {
        snprintf(err, errlen, "%s: no header line", path);
        free(buf);
        return -1;
    }
    *eol = '\0';
    if (eol > buf && eol[-1] == '\r') eol[-1] = '\0';
    size_t ncomma = 0;
    for (char *p = buf; *p; p++) ncomma += (*p == ',');
    if (ncomma < 1 || strncmp(buf, "time,", 5) != 0) {
        snprintf(err, errlen, "%s: header must start with 'time,' and name >= 1 column", path);
        free(buf);
        return -1;
    }
    t->ncol = ncomma;
    t->names = (char **)calloc(t->ncol, sizeof(char *));
    char *p = buf + 5;
    for (size_t j = 0; j < t->ncol; j++) {
        char *q = strchr(p, ',');
        size_t n = q ? (size_t)(q - p) : strlen(p);
        t->names[j] = (char *)malloc(n + 1);
        memcpy(t->names[j], p, n);
        t->names[j][n] = '\0';
        p = q ? q + 1 : p + n;
    }
    /* rows: count newlines for capacity */
    size_t cap = 1;
    for (char *r = eol + 1; *r; r++) cap += (*r == '\n');
    t->time = (double *)malloc(cap * sizeof(double));
    t->data = (double *)malloc(cap * t->ncol * sizeof(double));
    if (!t->time || !t->data) {
        snprintf(err, errlen, "%s: out of memory", path);
        free(buf);
        table_free(t);
        return -1;
    }
    char *r = eol + 1;
    size_t row = 0;
    while (*r) {
        char *end;
        while (*r == '\n' || *r == '\r') r++;
        if (!*r) break;
        double tv = strtod(r, &end);
        if (end == r || *end != ',') {
            snprintf(err, errlen, "%s: row %zu: bad time value", path, row + 2);
            free(buf);
            table_free(t);
            return -1;
        }
        r = end + 1;
        for (size_t j = 0; j < t->ncol; j++) {
            double v = strtod(r, &end);
            int last = (j + 1 == t->ncol);
            if (end == r || !(last ? (*end == '\n' || *end == '\r' || *end == '\0')
                                   : (*end == ','))) {
                snprintf(err, errlen, "%s: row %zu column %s: bad value", path, row + 2,
                         t->names[j]);
                free(buf);
                table_free(t);
                return -1;
            }
            if (!isfinite(v)) {
                snprintf(err, errlen, "%s: row %zu column %s: not finite", path, row + 2,
                         t->names[j]);
                free(buf);
                table_free(t);
                return -1;
            }
            t->data[row * t->ncol + j] = v;
            r = last ? end : end + 1;
        }
        if (row > 0 && !(tv > t->time[row - 1])) {
            snprintf(err, errlen, "%s: row %zu: time not strictly increasing", path, row + 2);
            free(buf);
            table_free(t);
            return -1;
        }
        t->time[row++] = tv;
    }
    free(buf);
    t->nrow = row;
    if (row < 2) {
        snprintf(err, errlen, "%s: needs at least two data rows", path);
        table_free(t);
        return -1;
    }
    return 0;
}

int table_column(const Table *t, const char *name) {
    for (size_t j = 0; j < t->ncol; j++)
        if (strcmp(t->names[j], name) == 0) return (int)j;
    return -1;
}

/* Largest i with time[i] <= x (0 if x < time[0]); binary search, so results never depend on
 * the history of calls. */
static size_t locate(const Table *t, double x) {
    size_t lo = 0, hi = t->nrow - 1;
    if (x <= t->time[0]) return 0;
    if (x >= t->time[hi]) return hi;
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (t->time[mid] <= x) lo = mid; else hi = mid;
    }
    return lo;
}

double table_value(const Table *t, int col, double x, int hold) {
    size_t n = t->nrow;
    if (x <= t->time[0]) return t->data[(size_t)col];
    if (x >= t->time[n - 1]) return t->data[(n - 1) * t->ncol + (size_t)col];
    size_t i = locate(t, x);
    double v0 = t->data[i * t->ncol + (size_t)col];
    if (hold) return v0;
    double v1 = t->data[(i + 1) * t->ncol + (size_t)col];
    double w = (x - t->time[i]) / (t->time[i + 1] - t->time[i]);
    return v0 + w * (v1 - v0);
}
