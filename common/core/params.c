#include "core/params.h"

#include <ini.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const epsil_param_desc table[] = {
#define SECTION(sec, help)
#define D(sec, key, def, lo, hi, help) \
    { #sec, #key, EPSIL_PARAM_DOUBLE, offsetof(epsil_params, sec.key), def, lo, hi, NULL, help },
#define I(sec, key, def, lo, hi, help) \
    { #sec, #key, EPSIL_PARAM_INT, offsetof(epsil_params, sec.key), def, lo, hi, NULL, help },
#define S(sec, key, def, help) \
    { #sec, #key, EPSIL_PARAM_STRING, offsetof(epsil_params, sec.key), 0, 0, 0, def, help },
#define END(sec)
#include "core/params.def"
#undef SECTION
#undef D
#undef I
#undef S
#undef END
};

static const struct { const char *name, *help; } sections[] = {
#define SECTION(sec, help) { #sec, help },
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
};

#define NPARAMS (sizeof table / sizeof table[0])
#define NSECTIONS (sizeof sections / sizeof sections[0])

const epsil_param_desc *epsil_params_table(size_t *count)
{
    if (count)
        *count = NPARAMS;
    return table;
}

const epsil_param_desc *epsil_params_find(const char *section, const char *key)
{
    for (size_t i = 0; i < NPARAMS; i++)
        if (strcmp(table[i].section, section) == 0 && strcmp(table[i].key, key) == 0)
            return &table[i];
    return NULL;
}

static int section_index(const char *name)
{
    for (size_t i = 0; i < NSECTIONS; i++)
        if (strcmp(sections[i].name, name) == 0)
            return (int)i;
    return -1;
}

void epsil_params_defaults(epsil_params *p)
{
    memset(p, 0, sizeof *p);
    for (size_t i = 0; i < NPARAMS; i++) {
        char *base = (char *)p + table[i].offset;
        switch (table[i].type) {
        case EPSIL_PARAM_DOUBLE: *(double *)base = table[i].def; break;
        case EPSIL_PARAM_INT: *(int *)base = (int)table[i].def; break;
        case EPSIL_PARAM_STRING: snprintf(base, EPSIL_PARAM_STR, "%s", table[i].def_str); break;
        }
    }
}

static const char *trim(char *s)
{
    while (*s == ' ' || *s == '\t')
        s++;
    size_t n = strlen(s);
    while (n > 0 && (s[n - 1] == ' ' || s[n - 1] == '\t' || s[n - 1] == '\r' || s[n - 1] == '\n'))
        s[--n] = '\0';
    return s;
}

static int set_desc(epsil_params *p, const epsil_param_desc *d, const char *value, epsil_error *err)
{
    char buf[EPSIL_PARAM_STR];
    snprintf(buf, sizeof buf, "%s", value);
    const char *v = trim(buf);
    if (*v == '\0')
        return epsil_fail(err, -EINVAL, "[%s] %s has no value", d->section, d->key);
    char *base = (char *)p + d->offset;
    if (d->type == EPSIL_PARAM_STRING) {
        if (strlen(value) >= EPSIL_PARAM_STR)
            return epsil_fail(err, -ENAMETOOLONG, "[%s] %s: value longer than %d characters",
                              d->section, d->key, EPSIL_PARAM_STR - 1);
        snprintf(base, EPSIL_PARAM_STR, "%s", v);
        return 0;
    }
    char *end = NULL;
    errno = 0;
    double x = strtod(v, &end);
    while (end && (*end == ' ' || *end == '\t'))
        end++;
    if (end == v || (end && *end != '\0') || errno == ERANGE || !isfinite(x))
        return epsil_fail(err, -EINVAL, "[%s] %s = '%s' is not a finite number", d->section, d->key, v);
    if (d->type == EPSIL_PARAM_INT && x != floor(x))
        return epsil_fail(err, -EINVAL, "[%s] %s = '%s' must be an integer", d->section, d->key, v);
    if (x < d->lo || x > d->hi)
        return epsil_fail(err, -ERANGE, "[%s] %s = %g is out of range [%g, %g]", d->section, d->key,
                          x, d->lo, d->hi);
    if (d->type == EPSIL_PARAM_INT)
        *(int *)base = (int)x;
    else
        *(double *)base = x;
    return 0;
}

int epsil_params_set(epsil_params *p, const char *section, const char *key, const char *value,
                     epsil_error *err)
{
    if (section_index(section) < 0)
        return epsil_fail(err, -ENOENT, "unknown section [%s]", section);
    const epsil_param_desc *d = epsil_params_find(section, key);
    if (!d)
        return epsil_fail(err, -ENOENT, "unknown key '%s' in section [%s]", key, section);
    return set_desc(p, d, value, err);
}

int epsil_params_set_arg(epsil_params *p, const char *assignment, epsil_error *err)
{
    char buf[512];
    snprintf(buf, sizeof buf, "%s", assignment);
    char *eq = strchr(buf, '=');
    char *dot = strchr(buf, '.');
    if (!eq || !dot || dot > eq)
        return epsil_fail(err, -EINVAL, "'%s': expected section.key=value", assignment);
    *eq = '\0';
    *dot = '\0';
    return epsil_params_set(p, trim(buf), trim(dot + 1), eq + 1, err);
}

int epsil_params_get_double(const epsil_params *p, const char *section, const char *key, double *out)
{
    const epsil_param_desc *d = epsil_params_find(section, key);
    if (!d || d->type == EPSIL_PARAM_STRING)
        return -ENOENT;
    const char *base = (const char *)p + d->offset;
    *out = d->type == EPSIL_PARAM_INT ? (double)*(const int *)base : *(const double *)base;
    return 0;
}

/* ---- INI loading: inih does the parsing; a counting reader gives the line of each key ---- */

struct load_ctx {
    epsil_params tmp;
    const char *path;
    FILE *f;
    int line;
    int header_line; /* line of the last [section] header read */
    epsil_error *err;
    unsigned char seen[NPARAMS];
    int section_line[NSECTIONS]; /* 0 = section absent */
    int failed;
};

static char *counting_reader(char *str, int num, void *stream)
{
    struct load_ctx *c = stream;
    char *r = fgets(str, num, c->f);
    if (r) {
        c->line++;
        const char *q = r;
        while (*q == ' ' || *q == '\t')
            q++;
        if (*q == '[') {
            c->header_line = c->line;
            /* inih skips a header without its ']' and files the keys under the section before */
            if (!c->failed && !strchr(q, ']')) {
                size_t n = strcspn(q, "\r\n");
                c->failed = 1;
                epsil_fail(c->err, -EINVAL, "%s:%d: section header '%.*s' has no closing ']'", c->path,
                           c->line, (int)(n > 64 ? 64 : n), q);
            }
        }
    }
    return r;
}

static int on_key(void *user, const char *section, const char *name, const char *value)
{
    struct load_ctx *c = user;
    if (c->failed)
        return 0;
    int si = section_index(section);
    if (si < 0 && !section[0]) {
        c->failed = 1;
        epsil_fail(c->err, -EINVAL, "%s:%d: key '%s' before any [section] header", c->path, c->line,
                   name ? name : "");
        return 0;
    }
    if (si < 0) {
        c->failed = 1;
        epsil_fail(c->err, -ENOENT, "%s:%d: unknown section [%s]", c->path, c->header_line, section);
        return 0;
    }
    if (!c->section_line[si])
        c->section_line[si] = c->header_line;
    if (!name) /* section header alone (INI_CALL_HANDLER_ON_NEW_SECTION builds) */
        return 1;
    const epsil_param_desc *d = epsil_params_find(section, name);
    if (!d) {
        c->failed = 1;
        epsil_fail(c->err, -ENOENT, "%s:%d: unknown key '%s' in section [%s]", c->path, c->line,
                   name, section);
        return 0;
    }
    size_t idx = (size_t)(d - table);
    if (c->seen[idx]) {
        c->failed = 1;
        epsil_fail(c->err, -EINVAL, "%s:%d: key '%s' in [%s] given twice", c->path, c->line, name,
                   section);
        return 0;
    }
    c->seen[idx] = 1;
    epsil_error e = { 0 };
    if (set_desc(&c->tmp, d, value ? value : "", &e) < 0) {
        c->failed = 1;
        epsil_fail(c->err, e.code, "%s:%d: %s", c->path, c->line, e.msg);
        return 0;
    }
    return 1;
}

int epsil_params_load(epsil_params *p, const char *path, epsil_error *err)
{
    struct load_ctx *c = calloc(1, sizeof *c);
    if (!c)
        return epsil_fail(err, -ENOMEM, "out of memory loading %s", path);
    c->tmp = *p;
    c->path = path;
    c->err = err;
    c->f = fopen(path, "r");
    if (!c->f) {
        int e = -errno;
        free(c);
        return epsil_fail(err, e, "%s: cannot open parameter file: %s", path, strerror(-e));
    }
    int rc = ini_parse_stream(counting_reader, c, on_key, c);
    fclose(c->f);
    if (!c->failed && rc > 0) {
        c->failed = 1;
        epsil_fail(err, -EINVAL, "%s:%d: syntax error (expected [section] or key = value)", path, rc);
    } else if (!c->failed && rc < 0) {
        c->failed = 1;
        epsil_fail(err, -EIO, "%s: read error", path);
    }
    /* a section that appears must be complete: no silent defaults inside a model section */
    for (size_t i = 0; !c->failed && i < NPARAMS; i++) {
        int si = section_index(table[i].section);
        if (c->section_line[si] && !c->seen[i]) {
            c->failed = 1;
            epsil_fail(err, -EINVAL, "%s:%d: section [%s] is missing key '%s'", path,
                       c->section_line[si], table[i].section, table[i].key);
        }
    }
    int ret = 0;
    if (c->failed)
        ret = err && err->code ? err->code : -EINVAL;
    else
        *p = c->tmp;
    free(c);
    return ret;
}

int epsil_params_write(const epsil_params *p, FILE *f)
{
    const char *cur = "";
    for (size_t i = 0; i < NPARAMS; i++) {
        const epsil_param_desc *d = &table[i];
        if (strcmp(cur, d->section) != 0) {
            int si = section_index(d->section);
            fprintf(f, "%s[%s]\n; %s\n", i ? "\n" : "", d->section, sections[si].help);
            cur = d->section;
        }
        const char *base = (const char *)p + d->offset;
        switch (d->type) {
        case EPSIL_PARAM_DOUBLE: fprintf(f, "%s = %.17g\n", d->key, *(const double *)base); break;
        case EPSIL_PARAM_INT: fprintf(f, "%s = %d\n", d->key, *(const int *)base); break;
        case EPSIL_PARAM_STRING: fprintf(f, "%s = %s\n", d->key, base); break;
        }
    }
    return ferror(f) ? -EIO : 0;
}

int epsil_params_write_file(const epsil_params *p, const char *path, epsil_error *err)
{
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot write: %s", tmp, strerror(errno));
    int rc = epsil_params_write(p, f);
    if (fclose(f) != 0 && rc == 0)
        rc = -EIO;
    if (rc == 0 && rename(tmp, path) != 0)
        rc = -errno;
    if (rc < 0) {
        unlink(tmp);
        return epsil_fail(err, rc, "%s: write failed", path);
    }
    return 0;
}

void epsil_params_help(FILE *f)
{
    const char *cur = "";
    for (size_t i = 0; i < NPARAMS; i++) {
        const epsil_param_desc *d = &table[i];
        if (strcmp(cur, d->section) != 0) {
            fprintf(f, "\n[%s]  %s\n", d->section, sections[section_index(d->section)].help);
            cur = d->section;
        }
        if (d->type == EPSIL_PARAM_STRING)
            fprintf(f, "  %-28s default %-12s %s\n", d->key, d->def_str, d->help);
        else
            fprintf(f, "  %-28s default %-12g range [%g, %g]  %s\n", d->key, d->def, d->lo, d->hi,
                    d->help);
    }
}

/* Unit of a key from its name suffix (the params.def convention: the longest known suffix
 * wins, so _N_per_m is N/m, not m), else from a "[unit]" in its help; "" when dimensionless. */
static const char *unit_of(const epsil_param_desc *d, char *buf, size_t n)
{
    static const struct { const char *suffix, *unit; } units[] = {
        { "_Nms_per_rad", "N·m·s/rad" }, { "_Nm_per_rad", "N·m/rad" }, { "_m_per_rad", "m/rad" },
        { "_N_per_m", "N/m" }, { "_Ns_per_m", "N·s/m" }, { "_Ns2_per_m2", "N·s²/m²" },
        { "_m_per_s", "m/s" }, { "_rad_per_s", "rad/s" }, { "_rad_per_m", "rad/m" },
        { "_N_per_A", "N/A" }, { "_A_per_N", "A/N" }, { "_A_per_Ns", "A/(N·s)" },
        { "_As_per_N", "A·s/N" }, { "_kgm2", "kg·m²" }, { "_kg", "kg" }, { "_mps2", "m/s²" },
        { "_mps", "m/s" }, { "_Nm", "N·m" }, { "_N", "N" }, { "_A", "A" }, { "_m", "m" },
        { "_rad", "rad" }, { "_s", "s" }, { "_hz", "Hz" }, { "_cycles", "cycles" },
        { "_sigma", "σ" },
    };
    size_t klen = strlen(d->key), best = 0;
    const char *unit = NULL;
    for (size_t i = 0; i < sizeof units / sizeof units[0]; i++) {
        size_t slen = strlen(units[i].suffix);
        if (slen > best && slen < klen && strcmp(d->key + klen - slen, units[i].suffix) == 0) {
            best = slen;
            unit = units[i].unit;
        }
    }
    if (unit)
        return unit;
    const char *open = strstr(d->help, " ["), *close = open ? strchr(open, ']') : NULL;
    if (!close)
        return "";
    snprintf(buf, n, "%.*s", (int)(close - open - 2), open + 2);
    return buf;
}

/* Markdown text of s: the "[unit]" that unit_of took out is left out, and the characters
 * markdown would read as emphasis or table cells are escaped. */
static void md_text(FILE *f, const char *s, int strip_unit)
{
    const char *open = strip_unit ? strstr(s, " [") : NULL, *close = open ? strchr(open, ']') : NULL;
    for (const char *c = s; *c; c++) {
        if (close && c == open) {
            c = close;
            continue;
        }
        if (strchr("\\*_|`<", *c))
            fputc('\\', f);
        fputc(*c, f);
    }
}

int epsil_params_write_markdown(FILE *f)
{
    fprintf(f, "# Parameters\n\n"
               "Generated by `epsil params --markdown` from `common/core/params.def`. Do not edit:\n"
               "change params.def, then `build/tools/epsil params --markdown > docs/parameters.md`\n"
               "(the unit test `docs-parameters` fails while the two differ). The conventions (sections,\n"
               "units in keys, `[truth]`, `--set`) are in [design.md](design.md#parameters).\n\n"
               "The unit is the key's suffix (`_N_per_m` is N/m; – is dimensionless). Ranges are\n"
               "inclusive; a value outside them is an error naming file, line and key.\n");
    const char *cur = "";
    for (size_t i = 0; i < NPARAMS; i++) {
        const epsil_param_desc *d = &table[i];
        if (strcmp(cur, d->section) != 0) {
            fprintf(f, "\n## [%s]\n\n", d->section);
            md_text(f, sections[section_index(d->section)].help, 0);
            fprintf(f, "\n\n| key | unit | default | range | meaning |\n|---|---|---|---|---|\n");
            cur = d->section;
        }
        char ubuf[64];
        const char *unit = unit_of(d, ubuf, sizeof ubuf);
        int unit_from_help = unit == ubuf;
        fprintf(f, "| `%s` | %s | ", d->key, unit[0] ? unit : "–");
        switch (d->type) {
        case EPSIL_PARAM_DOUBLE: fprintf(f, "%g | [%g, %g] | ", d->def, d->lo, d->hi); break;
        case EPSIL_PARAM_INT: fprintf(f, "%d | [%d, %d] | ", (int)d->def, (int)d->lo, (int)d->hi); break;
        case EPSIL_PARAM_STRING: fprintf(f, "`%s` | – | ", d->def_str); break;
        }
        md_text(f, d->help, unit_from_help);
        fprintf(f, " |\n");
    }
    return ferror(f) ? -EIO : 0;
}

void epsil_resolve_data_path(const char *path, char *out, size_t outlen)
{
    if (path[0] == '/' || access(path, R_OK) == 0)
        snprintf(out, outlen, "%s", path);
    else
        snprintf(out, outlen, "%s/%s", EPSIL_SOURCE_ROOT, path);
}
