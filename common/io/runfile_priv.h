/* Internal to common/io: shared by the run-file readers and writers. */
#ifndef EPSIL_IO_RUNFILE_PRIV_H
#define EPSIL_IO_RUNFILE_PRIV_H

#include <stddef.h>

#include "io/runfile.h"

/* Location prefix of a cell for error messages ("file:line:col: " or "file: row R: "). */
void epsil_run_loc(const epsil_run_table *t, size_t row, int col, char *buf, size_t len);

/* The sidecar JSON of a plain CSV, if there is one of ours: its metadata into t (runfile_plain.c). */
int epsil_run_read_sidecar(epsil_run_table *t, const char *csv, epsil_error *err);

#endif
