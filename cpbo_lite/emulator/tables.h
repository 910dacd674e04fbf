/* CSV time tables of the FMU's resources folder (weather, occupancy). */
#ifndef CPBO_TABLES_H
#define CPBO_TABLES_H

#include <stddef.h>

typedef struct {
    size_t nrow;
    size_t ncol;      /* data columns, without time */
    double *time;     /* [nrow] seconds of the year, strictly increasing */
    double *data;     /* [nrow * ncol] row-major */
    char **names;     /* [ncol] column names */
} Table;

/* A column the model needs, with the physical range of its values (a value outside it is a
 * wrong unit, a missing-value marker or garbage, never weather). */
typedef struct {
    const char *name;
    double lo, hi;
    const char *unit;
} ColumnSpec;

/* Read a CSV with a header line "time,NAME1,NAME2,...": numbers in the C locale, any line
 * ending (LF, CRLF, CR, mixed), an optional UTF-8 byte-order mark, blank lines skipped, the
 * final line ending optional, spaces and tabs around fields ignored. Every row must have as
 * many fields as the header, every value must be a finite number, times strictly increase,
 * and each of the nreq columns in req must exist with all its values in [lo, hi].
 * Returns 0 on success, else writes a message naming the file, line and column to err (size
 * errlen) and returns -1 with t empty. */
int table_read(Table *t, const char *path, const ColumnSpec *req, size_t nreq, char *err,
               size_t errlen);
void table_free(Table *t);
/* Index of the column called name, or -1. */
int table_column(const Table *t, const char *name);
/* Value of column col at time x: linear interpolation (hold=0) or zero-order hold of the row
 * at or before x (hold=1). x outside the table is clamped to its ends. */
double table_value(const Table *t, int col, double x, int hold);

#endif
