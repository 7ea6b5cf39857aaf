/* The parameter set of epsil, generated from params.def (each parameter declared once). */
#ifndef EPSIL_CORE_PARAMS_H
#define EPSIL_CORE_PARAMS_H

#include <stddef.h>
#include <stdio.h>

#include "core/error.h"

#define EPSIL_PARAM_STR 256

/* one struct per INI section: epsil_steering_params, epsil_friction_rack_params, ... */
#define SECTION(sec, help) typedef struct epsil_##sec##_params {
#define D(sec, key, def, lo, hi, help) double key;
#define I(sec, key, def, lo, hi, help) int key;
#define S(sec, key, def, help) char key[EPSIL_PARAM_STR];
#define END(sec) } epsil_##sec##_params;
#include "core/params.def"
#undef SECTION
#undef D
#undef I
#undef S
#undef END

typedef struct epsil_params {
#define SECTION(sec, help) epsil_##sec##_params sec;
#define D(...)
#define I(...)
#define S(...)
#define END(sec)
#include "core/params.def"
#undef SECTION
#undef D
#undef I
#undef S
#undef END
} epsil_params;

enum epsil_param_type { EPSIL_PARAM_DOUBLE, EPSIL_PARAM_INT, EPSIL_PARAM_STRING };

typedef struct epsil_param_desc {
    const char *section;
    const char *key;
    enum epsil_param_type type;
    size_t offset;          /* in epsil_params */
    double def, lo, hi;     /* numeric default and accepted range (inclusive) */
    const char *def_str;    /* string default */
    const char *help;
} epsil_param_desc;

const epsil_param_desc *epsil_params_table(size_t *count);
const epsil_param_desc *epsil_params_find(const char *section, const char *key);

void epsil_params_defaults(epsil_params *p);

/* Layer an INI file over p. Every section named in the file must be known and complete (all its
 * keys present); every key must be known, have a value, parse, and lie in its range. On error
 * p is left unchanged and err names file, line, section and key. Returns 0 or negative errno. */
int epsil_params_load(epsil_params *p, const char *path, epsil_error *err);

/* Set one parameter from text ("section.key=value" handled by epsil_params_set_arg). */
int epsil_params_set(epsil_params *p, const char *section, const char *key, const char *value,
                     epsil_error *err);
int epsil_params_set_arg(epsil_params *p, const char *assignment, epsil_error *err);

/* Numeric read/write by name (for diagnose and tools). */
int epsil_params_get_double(const epsil_params *p, const char *section, const char *key, double *out);

/* Write the full set as INI (all sections, all keys, units in the key names). */
int epsil_params_write(const epsil_params *p, FILE *f);
int epsil_params_write_file(const epsil_params *p, const char *path, epsil_error *err);

/* Help text of every parameter: section, key, default, range, description. */
void epsil_params_help(FILE *f);

/* The same as markdown, one table per section (key, unit from the key's suffix, default, range,
 * meaning): the text of docs/parameters.md. Returns 0 or -EIO. */
int epsil_params_write_markdown(FILE *f);

/* Resolve a data path (e.g. the .tir file): absolute as is, else relative to the source tree
 * (EPSIL_SOURCE_ROOT) unless it exists relative to the working directory. */
void epsil_resolve_data_path(const char *path, char *out, size_t outlen);

#endif
