/* Run tables and run files (DESIGN.md "Measured runs").
 *
 * A run is a table sampled uniformly in time: named columns (unit in the name suffix, SI:
 * t_s, rack_pos_m, tierod_force_left_N, ...), rows, stored column-major as doubles, plus
 * key=value metadata (manoeuvre, seed, build revision, the parameter set as INI text, ...).
 *
 * Files:
 *  - CSV: `# key=value` metadata lines (newline and backslash in values escaped as \n and \\),
 *    one header line of column names, then one line per row, `%.9g` (t_s `%.15g`), comma separated.
 *    '#' lines may also appear after the header (the streaming writer adds trailing metadata).
 *  - HDF5: group /run, one 1-D double dataset per column (creation order kept), a string
 *    attribute `unit` on each dataset derived from the name suffix, each metadata pair as a
 *    string attribute of /run (the parameter set is the attribute `params`).
 * Writers are atomic: PATH.tmp is written, then renamed over PATH; on failure the tmp is removed.
 * Readers check what every run must satisfy (see epsil_run_check) and name file:line:column.
 */
#ifndef EPSIL_IO_RUNFILE_H
#define EPSIL_IO_RUNFILE_H

#include <stddef.h>
#include <stdio.h>

#include "core/error.h"

typedef struct epsil_run_table {
    size_t ncols, nrows;
    char **names;          /* ncols column names */
    double **cols;         /* cols[c][r], each column holds nrows values */
    size_t nmeta;
    char **meta_keys, **meta_vals;
    char *source;          /* file it was read from (NULL if built in memory) */
    size_t *row_line;      /* CSV reads: 1-based file line of each row (NULL otherwise) */
    /* private: allocated capacity */
    size_t cap_rows, cap_cols, cap_meta;
} epsil_run_table;

/* Columns every measured run has (DESIGN.md); NULL-terminated, for epsil_run_validate. */
extern const char *const epsil_run_required_columns[];

epsil_run_table *epsil_run_table_new(void);
void epsil_run_table_free(epsil_run_table *t);

/* Add a column (filled with zeros for the rows present); returns its index or negative errno
 * (-EEXIST for a duplicate name, -EINVAL for an empty name or one with ',' or whitespace). */
int epsil_run_table_add_column(epsil_run_table *t, const char *name, epsil_error *err);
/* Append one row: values[ncols] in column order. */
int epsil_run_table_append_row(epsil_run_table *t, const double *values, epsil_error *err);
/* Resize to nrows rows (new rows are zero). */
int epsil_run_table_resize(epsil_run_table *t, size_t nrows, epsil_error *err);
/* Column index by name, -1 if absent. */
int epsil_run_table_find(const epsil_run_table *t, const char *name);
/* Column data by name, NULL if absent. */
const double *epsil_run_table_column(const epsil_run_table *t, const char *name);
double *epsil_run_table_column_mut(epsil_run_table *t, const char *name);

/* Metadata: set (replaces an existing key), get (NULL if absent). */
int epsil_run_table_set_meta(epsil_run_table *t, const char *key, const char *value, epsil_error *err);
int epsil_run_table_set_metaf(epsil_run_table *t, epsil_error *err, const char *key,
                              const char *fmt, ...) __attribute__((format(printf, 4, 5)));
const char *epsil_run_table_meta(const epsil_run_table *t, const char *key);

/* Metadata "params": the full parameter set as INI text (epsil_params_write), and back:
 * get layers the stored text over *p (initialise it first, e.g. epsil_params_defaults);
 * -ENOENT if the run has no "params". Metadata "build_rev": this build's revision. */
struct epsil_params;
int epsil_run_table_set_params(epsil_run_table *t, const struct epsil_params *p, epsil_error *err);
int epsil_run_table_get_params(const epsil_run_table *t, struct epsil_params *p, epsil_error *err);
int epsil_run_table_stamp(epsil_run_table *t, epsil_error *err);

/* Unit string from a column name's suffix: rack_pos_m -> "m", sw_torque_Nm -> "N.m",
 * vehicle_speed_mps -> "m/s", lat_acc_mps2 -> "m/s^2", k_N_per_m -> "N/m"; "1" when the
 * suffix is not a known unit (counters, states). Returns buf. */
const char *epsil_unit_of(const char *column, char *buf, size_t buflen);

/* What every run file must satisfy: at least 2 rows; every value finite; if a t_s column is
 * present: strictly increasing and uniform (each step within 1 % of the median step). */
int epsil_run_check(const epsil_run_table *t, epsil_error *err);
/* What a command needs of a run: every column in `required` (NULL-terminated; NULL means
 * epsil_run_required_columns) present and finite, at least 2 rows, t_s (if present) strictly
 * increasing and uniform. Columns not in `required` are not looked at: a NaN in a column the
 * command does not use does not refuse the run. */
int epsil_run_validate(const epsil_run_table *t, const char *const *required, epsil_error *err);
/* Every column in cols present and finite (file:line:column of the first bad value). */
int epsil_run_check_columns(const epsil_run_table *t, const char *const *cols, epsil_error *err);
/* t_s (if present) finite, strictly increasing and uniform. */
int epsil_run_check_time(const epsil_run_table *t, epsil_error *err);

/* What the readers (epsil_run_read) check: a column, at least 2 rows, and a time axis t_s that
 * is uniform once masked by epsil_run_mask_time. The values of the other columns are checked by
 * the command that uses them (epsil_run_validate with its columns). */
int epsil_run_check_read(epsil_run_table *t, epsil_error *err);
/* Masking of a measured run's time faults: a sample lost (a step of m whole periods, m - 1 rows
 * missing) is filled by linear interpolation between its neighbours, a repeated or backwards
 * time stamp (a step <= 0) drops that row; the period is the median positive step. Applied
 * only if the run fails epsil_run_check_time as it stands, every fault is one of the two, and
 * (missing + repeated) / rows <= max_share; else refused with epsil_run_check_time's message
 * and the counts. The counts go into the metadata: masked_missing_rows, masked_repeated_rows,
 * masked_share. A run without faults is left bit for bit. */
#define EPSIL_RUN_MASK_MAX_SHARE 0.01   /* 1 % of the rows */
int epsil_run_mask_time(epsil_run_table *t, double max_share, epsil_error *err);

/* Sample step of the t_s column (mean), 0 if absent/too short. */
double epsil_run_table_dt(const epsil_run_table *t);

/* File I/O. *_write is atomic. epsil_run_write picks HDF5 for .h5/.hdf5/.hdf, else CSV.
 * epsil_run_read detects the format from the content (HDF5 signature, else text CSV). */
int epsil_run_write_csv(const epsil_run_table *t, const char *path, epsil_error *err);
int epsil_run_read_csv(const char *path, epsil_run_table **out, epsil_error *err);
int epsil_run_write_hdf5(const epsil_run_table *t, const char *path, epsil_error *err);
int epsil_run_read_hdf5(const char *path, epsil_run_table **out, epsil_error *err);
int epsil_run_write(const epsil_run_table *t, const char *path, epsil_error *err);
/* Plain CSV: the header line first and no '#' lines (pandas.read_csv reads it as it is), the
 * metadata in a sidecar JSON (epsil_run_sidecar_path: OUT.csv -> OUT.json, else OUT + .json):
 * {"format": "epsil-run-meta/1", "csv", "rows", "columns": [{"name", "unit"}], "meta": {k: v}}.
 * Both files atomic, both or neither. epsil_run_read_csv takes either form: with no '#' line
 * for a key, the sidecar's value is used (a JSON of another format is ignored). */
#define EPSIL_RUN_SIDECAR_FORMAT "epsil-run-meta/1"
int epsil_run_write_csv_plain(const epsil_run_table *t, const char *path, epsil_error *err);
int epsil_run_sidecar_path(const char *csv, char *out, size_t len, epsil_error *err);
int epsil_run_read(const char *path, epsil_run_table **out, epsil_error *err);

/* Streaming CSV writer for long simulations (memory stays bounded): the header table gives the
 * column names and the leading metadata (its rows are ignored). Rows go to PATH.tmp; close
 * flushes, fsyncs and renames to PATH; abort (or a failed close) removes the tmp. */
typedef struct epsil_run_csv_writer epsil_run_csv_writer;
epsil_run_csv_writer *epsil_run_csv_open(const char *path, const epsil_run_table *header,
                                         epsil_error *err);
int epsil_run_csv_append(epsil_run_csv_writer *w, const double *values, epsil_error *err);
/* A metadata line at the current position (e.g. totals known only at the end). */
int epsil_run_csv_meta(epsil_run_csv_writer *w, const char *key, const char *value, epsil_error *err);
size_t epsil_run_csv_rows(const epsil_run_csv_writer *w);
int epsil_run_csv_close(epsil_run_csv_writer *w, epsil_error *err); /* frees w */
void epsil_run_csv_abort(epsil_run_csv_writer *w);                 /* frees w */

/* Helpers shared by the writers (also used by plot/analyze): temp path and commit. */
int epsil_atomic_tmp_path(const char *path, char *tmp, size_t tmplen, epsil_error *err);
int epsil_atomic_commit(const char *tmp, const char *path, epsil_error *err);

#endif
