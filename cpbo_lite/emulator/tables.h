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

/* Read a CSV with a header line "time,NAME1,NAME2,...". Returns 0 on success, else writes a
 * message to err (size errlen) and returns -1. */
int table_read(Table *t, const char *path, char *err, size_t errlen);
void table_free(Table *t);
/* Index of the column called name, or -1. */
int table_column(const Table *t, const char *name);
/* Value of column col at time x: linear interpolation (hold=0) or zero-order hold of the row
 * at or before x (hold=1). x outside the table is clamped to its ends. */
double table_value(const Table *t, int col, double x, int hold);

#endif
