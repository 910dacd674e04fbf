/* CSV time tables: reading and interpolation. */
#include "tables.h"

#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* Files larger than this are refused rather than read (a year at 60 s is ~40 MB). */
#define MAX_FILE_BYTES ((size_t)1 << 30)
/* Longest field that can hold a number (17 significant digits, sign, exponent, spaces). */
#define MAX_NUMBER_CHARS 63

/* The whole file in a NUL-terminated buffer of *len bytes, or NULL with err set. */
static char *read_all(const char *path, size_t *len, char *err, size_t errlen) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "cannot read %s: %s", path, strerror(errno));
        return NULL;
    }
    struct stat st;
    if (fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
        snprintf(err, errlen, "cannot read %s: not a regular file", path);
        fclose(f);
        return NULL;
    }
    if ((unsigned long long)st.st_size > MAX_FILE_BYTES) {
        snprintf(err, errlen, "%s: %lld bytes, more than the %zu this reader accepts", path,
                 (long long)st.st_size, MAX_FILE_BYTES);
        fclose(f);
        return NULL;
    }
    size_t n = (size_t)st.st_size;
    char *buf = (char *)malloc(n + 1);
    if (!buf) {
        snprintf(err, errlen, "%s: out of memory", path);
        fclose(f);
        return NULL;
    }
    size_t got = fread(buf, 1, n, f);
    int bad = ferror(f);
    fclose(f);
    if (bad) {
        snprintf(err, errlen, "cannot read %s: read error", path);
        free(buf);
        return NULL;
    }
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

/* One line of the file: [p, p + n), without its terminator. */
typedef struct {
    const char *p;
    size_t n;
} Span;

/* The line starting at *cur (ends at LF, CRLF, CR or the end of the buffer); advances *cur
 * past its terminator. Call only while *cur < end. */
static Span next_line(const char **cur, const char *end) {
    const char *p = *cur, *q = p;
    while (q < end && *q != '\n' && *q != '\r') q++;
    Span s = {p, (size_t)(q - p)};
    if (q < end) q += (*q == '\r' && q + 1 < end && q[1] == '\n') ? 2 : 1;
    *cur = q;
    return s;
}

static int is_blank(char ch) { return ch == ' ' || ch == '\t'; }

static Span trim(Span s) {
    while (s.n > 0 && is_blank(s.p[0])) s.p++, s.n--;
    while (s.n > 0 && is_blank(s.p[s.n - 1])) s.n--;
    return s;
}

/* Next comma-separated field of *line (trimmed); *line shrinks past it and its comma. */
static Span next_field(Span *line) {
    const char *c = (const char *)memchr(line->p, ',', line->n);
    size_t k = c ? (size_t)(c - line->p) : line->n;
    Span f = {line->p, k};
    line->p += c ? k + 1 : k;
    line->n -= c ? k + 1 : k;
    return trim(f);
}

static size_t count_fields(Span line) {
    size_t n = 1;
    for (size_t i = 0; i < line.n; i++) n += line.p[i] == ',';
    return n;
}

/* A printable excerpt of s for messages (at most 32 characters, '?' for control bytes). */
static const char *excerpt(Span s, char *out, size_t outlen) {
    size_t k = 0, m = s.n < 32 ? s.n : 32;
    for (size_t i = 0; i < m && k + 1 < outlen; i++) {
        unsigned char ch = (unsigned char)s.p[i];
        out[k++] = (ch < 0x20 || ch == 0x7f) ? '?' : (char)ch;
    }
    if (s.n > m && k + 4 < outlen) out[k++] = '.', out[k++] = '.', out[k++] = '.';
    out[k] = '\0';
    return out;
}

/* Parse the whole field f as a finite number into *v: 0, or -1 with a message. */
static int parse_number(Span f, double *v, const char *path, size_t line, const char *col,
                        char *err, size_t errlen) {
    char buf[MAX_NUMBER_CHARS + 1], ex[40];
    if (f.n == 0) {
        snprintf(err, errlen, "%s line %zu, column %s: empty field", path, line, col);
        return -1;
    }
    if (f.n > MAX_NUMBER_CHARS) {
        snprintf(err, errlen, "%s line %zu, column %s: '%s' is not a number", path, line, col,
                 excerpt(f, ex, sizeof(ex)));
        return -1;
    }
    memcpy(buf, f.p, f.n);
    buf[f.n] = '\0';
    char *end;
    double x = strtod(buf, &end);
    if (end != buf + f.n) {
        snprintf(err, errlen, "%s line %zu, column %s: '%s' is not a number", path, line, col,
                 excerpt(f, ex, sizeof(ex)));
        return -1;
    }
    if (!isfinite(x)) {
        snprintf(err, errlen, "%s line %zu, column %s: '%s' is not a finite number", path,
                 line, col, excerpt(f, ex, sizeof(ex)));
        return -1;
    }
    *v = x;
    return 0;
}

/* The header line: column names after "time". 0, or -1 with a message. */
static int parse_header(Table *t, Span line, size_t lineno, const char *path, char *err,
                        size_t errlen) {
    char ex[40];
    size_t nf = count_fields(line);
    Span f = next_field(&line);
    if (!(f.n == 4 && memcmp(f.p, "time", 4) == 0)) {
        snprintf(err, errlen, "%s line %zu: the header must start with the column time, not "
                 "'%s'", path, lineno, excerpt(f, ex, sizeof(ex)));
        return -1;
    }
    if (nf < 2) {
        snprintf(err, errlen, "%s line %zu: the header names no data column after time", path,
                 lineno);
        return -1;
    }
    t->names = (char **)calloc(nf - 1, sizeof(char *));
    if (!t->names) {
        snprintf(err, errlen, "%s: out of memory", path);
        return -1;
    }
    for (size_t j = 0; j + 1 < nf; j++) {
        f = next_field(&line);
        if (f.n == 0) {
            snprintf(err, errlen, "%s line %zu: field %zu of the header (a column name) is "
                     "empty", path, lineno, j + 2);
            return -1;
        }
        for (size_t i = 0; i < t->ncol; i++) {
            if (strlen(t->names[i]) == f.n && memcmp(t->names[i], f.p, f.n) == 0) {
                snprintf(err, errlen, "%s line %zu: column %s appears twice in the header",
                         path, lineno, t->names[i]);
                return -1;
            }
        }
        t->names[j] = (char *)malloc(f.n + 1);
        if (!t->names[j]) {
            snprintf(err, errlen, "%s: out of memory", path);
            return -1;
        }
        memcpy(t->names[j], f.p, f.n);
        t->names[j][f.n] = '\0';
        t->ncol = j + 1;
    }
    return 0;
}

static int parse(Table *t, const char *buf, size_t len, const char *path, const ColumnSpec *req,
                 size_t nreq, char *err, size_t errlen) {
    const char *end = buf + len, *cur = buf;
    const char *nul = (const char *)memchr(buf, '\0', len);
    if (len >= 3 && memcmp(buf, "\xef\xbb\xbf", 3) == 0) cur += 3; /* UTF-8 byte-order mark */
    /* lines (an upper bound on the data rows) and the position of a NUL byte, if any */
    size_t nline = 0;
    for (const char *p = cur; p < end; nline++) {
        Span s = next_line(&p, end);
        if (nul && nul >= s.p && nul <= s.p + s.n) {
            snprintf(err, errlen, "%s line %zu: NUL byte (not a UTF-8 text file; UTF-16 is "
                     "not supported)", path, nline + 1);
            return -1;
        }
    }
    /* header: the first line that is not blank */
    size_t lineno = 0;
    Span line = {NULL, 0};
    while (cur < end) {
        line = trim(next_line(&cur, end));
        lineno++;
        if (line.n > 0) break;
    }
    if (line.n == 0) {
        snprintf(err, errlen, "%s is empty (no header line)", path);
        return -1;
    }
    if (parse_header(t, line, lineno, path, err, errlen) != 0) return -1;
    /* required columns and their ranges, by table column */
    const ColumnSpec **spec = (const ColumnSpec **)calloc(t->ncol, sizeof(*spec));
    if (!spec) {
        snprintf(err, errlen, "%s: out of memory", path);
        return -1;
    }
    for (size_t k = 0; k < nreq; k++) {
        int j = table_column(t, req[k].name);
        if (j < 0) {
            snprintf(err, errlen, "%s: no column %s in the header (line %zu)", path,
                     req[k].name, lineno);
            free(spec);
            return -1;
        }
        spec[j] = &req[k];
    }
    size_t cap = nline - lineno + 1;
    if (cap > SIZE_MAX / sizeof(double) / (t->ncol + 1)) {
        snprintf(err, errlen, "%s: too many rows", path);
        free(spec);
        return -1;
    }
    t->time = (double *)malloc(cap * sizeof(double));
    t->data = (double *)malloc(cap * t->ncol * sizeof(double));
    if (!t->time || !t->data) {
        snprintf(err, errlen, "%s: out of memory", path);
        free(spec);
        return -1;
    }
    size_t prev_line = 0;
    int rc = 0;
    while (cur < end && rc == 0) {
        line = trim(next_line(&cur, end));
        lineno++;
        if (line.n == 0) continue;
        size_t nf = count_fields(line);
        if (nf != t->ncol + 1) {
            snprintf(err, errlen, "%s line %zu has %zu fields, the header has %zu", path, lineno,
                     nf, t->ncol + 1);
            rc = -1;
            break;
        }
        if (t->nrow >= cap) { /* cannot happen: cap counts every line */
            snprintf(err, errlen, "%s line %zu: more rows than lines", path, lineno);
            rc = -1;
            break;
        }
        double tv;
        rc = parse_number(next_field(&line), &tv, path, lineno, "time", err, errlen);
        if (rc == 0 && t->nrow > 0 && !(tv > t->time[t->nrow - 1])) {
            snprintf(err, errlen, "%s line %zu: time %.17g is not after %.17g on line %zu "
                     "(times must be strictly increasing)", path, lineno, tv,
                     t->time[t->nrow - 1], prev_line);
            rc = -1;
        }
        double *row = t->data + t->nrow * t->ncol;
        for (size_t j = 0; j < t->ncol && rc == 0; j++) {
            rc = parse_number(next_field(&line), &row[j], path, lineno, t->names[j], err,
                              errlen);
            const ColumnSpec *c = spec[j];
            if (rc == 0 && c && !(row[j] >= c->lo && row[j] <= c->hi)) {
                snprintf(err, errlen, "%s line %zu, column %s: %.10g %s is outside the "
                         "physical range [%g, %g] %s", path, lineno, t->names[j], row[j],
                         c->unit, c->lo, c->hi, c->unit);
                rc = -1;
            }
        }
        if (rc == 0) {
            t->time[t->nrow++] = tv;
            prev_line = lineno;
        }
    }
    free(spec);
    if (rc == 0 && t->nrow < 2) {
        snprintf(err, errlen, "%s: needs at least two data rows, has %zu", path, t->nrow);
        rc = -1;
    }
    return rc;
}

int table_read(Table *t, const char *path, const ColumnSpec *req, size_t nreq, char *err,
               size_t errlen) {
    memset(t, 0, sizeof(*t));
    size_t len = 0;
    char *buf = read_all(path, &len, err, errlen);
    if (!buf) return -1;
    /* numbers are read in the C locale whatever the host process has set */
    locale_t cloc = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
    locale_t old = cloc ? uselocale(cloc) : (locale_t)0;
    int rc = parse(t, buf, len, path, req, nreq, err, errlen);
    if (cloc) {
        uselocale(old);
        freelocale(cloc);
    }
    free(buf);
    if (rc != 0) table_free(t);
    return rc;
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
