/* PAC2002 pure-slip tyre and the .tir reader (see tyre.h). */
#include "model/tyre.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* ---------------------------------------------------------------------------------------- */
/* .tir reader                                                                               */

typedef struct tir_entry {
    int section;       /* index into sections */
    int line;
    char key[64];
    int is_str;
    double num;
    char str[128];
} tir_entry;

typedef struct tir_section {
    char name[64];
    int line;
} tir_section;

struct epsil_tir {
    char path[512];
    tir_section *sec;
    int nsec, capsec;
    tir_entry *ent;
    int nent, capent;
};

void epsil_tir_free(epsil_tir *f)
{
    if (!f)
        return;
    free(f->sec);
    free(f->ent);
    free(f);
}

static char *trim(char *s)
{
    while (*s && isspace((unsigned char)*s))
        s++;
    size_t n = strlen(s);
    while (n > 0 && isspace((unsigned char)s[n - 1]))
        s[--n] = '\0';
    return s;
}

static int is_ident(const char *s)
{
    if (!(isalpha((unsigned char)*s) || *s == '_'))
        return 0;
    for (; *s; s++)
        if (!(isalnum((unsigned char)*s) || *s == '_'))
            return 0;
    return 1;
}

/* rest of a line after a value: empty or a comment */
static int rest_ok(const char *s)
{
    while (*s && isspace((unsigned char)*s))
        s++;
    return *s == '\0' || *s == '$' || *s == '!';
}

static int find_section(const epsil_tir *f, const char *name)
{
    for (int i = 0; i < f->nsec; i++)
        if (strcasecmp(f->sec[i].name, name) == 0)
            return i;
    return -1;
}

static const tir_entry *find_entry(const epsil_tir *f, int sec, const char *key)
{
    for (int i = 0; i < f->nent; i++)
        if (f->ent[i].section == sec && strcasecmp(f->ent[i].key, key) == 0)
            return &f->ent[i];
    return NULL;
}

static int parse_line(epsil_tir *f, char *raw, int lineno, int *cur, int *in_table,
                      epsil_error *err)
{
    char *s = trim(raw);
    if (*s == '\0' || *s == '$' || *s == '!' || *s == '#')
        return 0;
    if (*s == '[') {
        char *close = strchr(s, ']');
        if (!close || !rest_ok(close + 1))
            return epsil_fail(err, -EINVAL, "%s:%d: malformed section line '%s'", f->path, lineno, s);
        *close = '\0';
        char *name = trim(s + 1);
        if (!is_ident(name) || strlen(name) >= sizeof f->sec[0].name)
            return epsil_fail(err, -EINVAL, "%s:%d: bad section name '%s'", f->path, lineno, name);
        if (find_section(f, name) >= 0)
            return epsil_fail(err, -EINVAL, "%s:%d: section [%s] appears twice", f->path, lineno, name);
        if (f->nsec == f->capsec) {
            int nc = f->capsec ? 2 * f->capsec : 16;
            tir_section *n = realloc(f->sec, (size_t)nc * sizeof *n);
            if (!n)
                return epsil_fail(err, -ENOMEM, "%s: out of memory", f->path);
            f->sec = n;
            f->capsec = nc;
        }
        snprintf(f->sec[f->nsec].name, sizeof f->sec[0].name, "%s", name);
        f->sec[f->nsec].line = lineno;
        *cur = f->nsec++;
        *in_table = 0;
        return 0;
    }
    if (*s == '{') {
        if (!strchr(s, '}'))
            return epsil_fail(err, -EINVAL, "%s:%d: malformed table header '%s' (no '}')", f->path,
                              lineno, s);
        if (*cur < 0)
            return epsil_fail(err, -EINVAL, "%s:%d: table outside any [SECTION]", f->path, lineno);
        *in_table = 1;
        return 0;
    }
    char *eq = strchr(s, '=');
    if (!eq) {
        if (*in_table) { /* a table row: numbers only */
            char *p = s;
            int n = 0;
            while (*p && *p != '$' && *p != '!') {
                char *end;
                strtod(p, &end);
                if (end == p)
                    return epsil_fail(err, -EINVAL, "%s:%d: malformed table row '%s'", f->path,
                                      lineno, s);
                n++;
                p = end;
                while (*p && isspace((unsigned char)*p))
                    p++;
            }
            if (n == 0)
                return epsil_fail(err, -EINVAL, "%s:%d: malformed table row '%s'", f->path, lineno, s);
            return 0;
        }
        return epsil_fail(err, -EINVAL, "%s:%d: malformed line (expected KEY = value): '%s'",
                          f->path, lineno, s);
    }
    *eq = '\0';
    char *key = trim(s);
    char *val = trim(eq + 1);
    if (!is_ident(key) || strlen(key) >= sizeof f->ent[0].key)
        return epsil_fail(err, -EINVAL, "%s:%d: malformed key '%s'", f->path, lineno, key);
    if (*cur < 0)
        return epsil_fail(err, -EINVAL, "%s:%d: key %s outside any [SECTION]", f->path, lineno, key);
    if (find_entry(f, *cur, key))
        return epsil_fail(err, -EINVAL, "%s:%d: key %s appears twice in [%s]", f->path, lineno, key,
                          f->sec[*cur].name);
    tir_entry e;
    memset(&e, 0, sizeof e);
    e.section = *cur;
    e.line = lineno;
    snprintf(e.key, sizeof e.key, "%s", key);
    if (*val == '\'' || *val == '"') {
        char q = *val;
        char *close = strchr(val + 1, q);
        if (!close)
            return epsil_fail(err, -EINVAL, "%s:%d: unterminated string for %s", f->path, lineno, key);
        if (!rest_ok(close + 1))
            return epsil_fail(err, -EINVAL, "%s:%d: junk after the string value of %s", f->path,
                              lineno, key);
        *close = '\0';
        e.is_str = 1;
        snprintf(e.str, sizeof e.str, "%s", val + 1);
    } else {
        if (*val == '\0' || *val == '$' || *val == '!')
            return epsil_fail(err, -EINVAL, "%s:%d: key %s has no value", f->path, lineno, key);
        char *end;
        errno = 0;
        double v = strtod(val, &end);
        if (end == val || errno == ERANGE || !isfinite(v) || !rest_ok(end))
            return epsil_fail(err, -EINVAL, "%s:%d: bad number '%s' for %s", f->path, lineno, val, key);
        e.num = v;
    }
    if (f->nent == f->capent) {
        int nc = f->capent ? 2 * f->capent : 128;
        tir_entry *n = realloc(f->ent, (size_t)nc * sizeof *n);
        if (!n)
            return epsil_fail(err, -ENOMEM, "%s: out of memory", f->path);
        f->ent = n;
        f->capent = nc;
    }
    f->ent[f->nent++] = e;
    return 0;
}

int epsil_tir_parse(const char *path, epsil_tir **ret, epsil_error *err)
{
    *ret = NULL;
    FILE *fp = fopen(path, "r");
    if (!fp)
        return epsil_fail(err, -errno, "%s: cannot open tyre file: %s", path, strerror(errno));
    epsil_tir *f = calloc(1, sizeof *f);
    if (!f) {
        fclose(fp);
        return epsil_fail(err, -ENOMEM, "%s: out of memory", path);
    }
    snprintf(f->path, sizeof f->path, "%s", path);
    char *line = NULL;
    size_t cap = 0;
    int lineno = 0, cur = -1, in_table = 0, rc = 0;
    while (getline(&line, &cap, fp) >= 0) {
        lineno++;
        if (strlen(line) > 4000) {
            rc = epsil_fail(err, -EINVAL, "%s:%d: line too long", path, lineno);
            break;
        }
        rc = parse_line(f, line, lineno, &cur, &in_table, err);
        if (rc < 0)
            break;
    }
    free(line);
    if (rc == 0 && ferror(fp))
        rc = epsil_fail(err, -EIO, "%s: read error", path);
    fclose(fp);
    if (rc == 0 && f->nsec == 0)
        rc = epsil_fail(err, -EINVAL, "%s: no [SECTION] found (not a .tir file?)", path);
    if (rc < 0) {
        epsil_tir_free(f);
        return rc;
    }
    *ret = f;
    return 0;
}

int epsil_tir_get(const epsil_tir *f, const char *section, const char *key, double *out,
                  epsil_error *err)
{
    int s = find_section(f, section);
    if (s < 0)
        return epsil_fail(err, -ENOENT, "%s: missing section [%s] (needed for key %s)", f->path,
                          section, key);
    const tir_entry *e = find_entry(f, s, key);
    if (!e)
        return epsil_fail(err, -ENOENT, "%s: section [%s] (line %d): missing key %s", f->path,
                          section, f->sec[s].line, key);
    if (e->is_str)
        return epsil_fail(err, -EINVAL, "%s:%d: [%s] %s: expected a number, got '%s'", f->path,
                          e->line, section, key, e->str);
    *out = e->num;
    return 0;
}

const char *epsil_tir_get_str(const epsil_tir *f, const char *section, const char *key)
{
    int s = find_section(f, section);
    if (s < 0)
        return NULL;
    const tir_entry *e = find_entry(f, s, key);
    return e && e->is_str ? e->str : NULL;
}

/* ---------------------------------------------------------------------------------------- */
/* PAC2002 pure side slip                                                                    */

struct epsil_tyre {
    epsil_tyre_coeffs c;
};

typedef struct coeff_ref {
    const char *section, *key;
    size_t off;
    int optional;
    double def;
} coeff_ref;

#define C_(sec, k) { sec, #k, offsetof(epsil_tyre_coeffs, k), 0, 0.0 }
#define O_(sec, k, d) { sec, #k, offsetof(epsil_tyre_coeffs, k), 1, d }
static const coeff_ref coeff_table[] = {
    C_("VERTICAL", FNOMIN),
    { "DIMENSION", "UNLOADED_RADIUS", offsetof(epsil_tyre_coeffs, R0), 0, 0.0 },
    C_("SCALING_COEFFICIENTS", LFZO), C_("SCALING_COEFFICIENTS", LCY),
    C_("SCALING_COEFFICIENTS", LMUY), C_("SCALING_COEFFICIENTS", LEY),
    C_("SCALING_COEFFICIENTS", LKY), C_("SCALING_COEFFICIENTS", LHY),
    C_("SCALING_COEFFICIENTS", LVY), C_("SCALING_COEFFICIENTS", LGAY),
    C_("SCALING_COEFFICIENTS", LTR), C_("SCALING_COEFFICIENTS", LRES),
    C_("SCALING_COEFFICIENTS", LGAZ),
    C_("LATERAL_COEFFICIENTS", PCY1), C_("LATERAL_COEFFICIENTS", PDY1),
    C_("LATERAL_COEFFICIENTS", PDY2), C_("LATERAL_COEFFICIENTS", PDY3),
    C_("LATERAL_COEFFICIENTS", PEY1), C_("LATERAL_COEFFICIENTS", PEY2),
    C_("LATERAL_COEFFICIENTS", PEY3), C_("LATERAL_COEFFICIENTS", PEY4),
    C_("LATERAL_COEFFICIENTS", PKY1), C_("LATERAL_COEFFICIENTS", PKY2),
    C_("LATERAL_COEFFICIENTS", PKY3), C_("LATERAL_COEFFICIENTS", PHY1),
    C_("LATERAL_COEFFICIENTS", PHY2), C_("LATERAL_COEFFICIENTS", PHY3),
    C_("LATERAL_COEFFICIENTS", PVY1), C_("LATERAL_COEFFICIENTS", PVY2),
    C_("LATERAL_COEFFICIENTS", PVY3), C_("LATERAL_COEFFICIENTS", PVY4),
    C_("ALIGNING_COEFFICIENTS", QBZ1), C_("ALIGNING_COEFFICIENTS", QBZ2),
    C_("ALIGNING_COEFFICIENTS", QBZ3), C_("ALIGNING_COEFFICIENTS", QBZ4),
    C_("ALIGNING_COEFFICIENTS", QBZ5), C_("ALIGNING_COEFFICIENTS", QBZ9),
    O_("ALIGNING_COEFFICIENTS", QBZ10, 0.0), C_("ALIGNING_COEFFICIENTS", QCZ1),
    C_("ALIGNING_COEFFICIENTS", QDZ1), C_("ALIGNING_COEFFICIENTS", QDZ2),
    C_("ALIGNING_COEFFICIENTS", QDZ3), C_("ALIGNING_COEFFICIENTS", QDZ4),
    C_("ALIGNING_COEFFICIENTS", QDZ6), C_("ALIGNING_COEFFICIENTS", QDZ7),
    C_("ALIGNING_COEFFICIENTS", QDZ8), C_("ALIGNING_COEFFICIENTS", QDZ9),
    C_("ALIGNING_COEFFICIENTS", QEZ1), C_("ALIGNING_COEFFICIENTS", QEZ2),
    C_("ALIGNING_COEFFICIENTS", QEZ3), C_("ALIGNING_COEFFICIENTS", QEZ4),
    C_("ALIGNING_COEFFICIENTS", QEZ5), C_("ALIGNING_COEFFICIENTS", QHZ1),
    C_("ALIGNING_COEFFICIENTS", QHZ2), C_("ALIGNING_COEFFICIENTS", QHZ3),
    C_("ALIGNING_COEFFICIENTS", QHZ4),
    O_("MODEL", VXLOW, 1.0),
    O_("VERTICAL_FORCE_RANGE", FZMIN, 0.0), O_("VERTICAL_FORCE_RANGE", FZMAX, 1e9),
};

static int check_coeffs(const epsil_tyre_coeffs *c, const char *who, epsil_error *err)
{
    if (!(c->FNOMIN > 0) || !(c->LFZO > 0))
        return epsil_fail(err, -EINVAL, "%s: FNOMIN*LFZO must be > 0", who);
    if (!(c->R0 > 0))
        return epsil_fail(err, -EINVAL, "%s: UNLOADED_RADIUS must be > 0", who);
    if (c->PCY1 * c->LCY == 0 || c->PKY2 == 0)
        return epsil_fail(err, -EINVAL, "%s: PCY1*LCY and PKY2 must be non-zero", who);
    if (c->LMUY == 0)
        return epsil_fail(err, -EINVAL, "%s: LMUY must be non-zero", who);
    return 0;
}

int epsil_tyre_new_coeffs(const epsil_tyre_coeffs *c, epsil_tyre **ret, epsil_error *err)
{
    *ret = NULL;
    int rc = check_coeffs(c, "tyre", err);
    if (rc < 0)
        return rc;
    epsil_tyre *t = calloc(1, sizeof *t);
    if (!t)
        return epsil_fail(err, -ENOMEM, "tyre: out of memory");
    t->c = *c;
    *ret = t;
    return 0;
}

int epsil_tyre_load(const char *path, epsil_tyre **ret, epsil_error *err)
{
    *ret = NULL;
    epsil_tir *f;
    int rc = epsil_tir_parse(path, &f, err);
    if (rc < 0)
        return rc;
    epsil_tyre_coeffs c;
    memset(&c, 0, sizeof c);
    const char *fmt = epsil_tir_get_str(f, "MODEL", "PROPERTY_FILE_FORMAT");
    if (!fmt) {
        rc = epsil_fail(err, -ENOENT, "%s: [MODEL] PROPERTY_FILE_FORMAT missing (expected 'PAC2002')",
                        path);
        goto out;
    }
    if (strcasecmp(fmt, "PAC2002") != 0) {
        rc = epsil_fail(err, -ENOTSUP, "%s: PROPERTY_FILE_FORMAT '%s' not supported (supported: PAC2002)",
                        path, fmt);
        goto out;
    }
    for (size_t i = 0; i < sizeof coeff_table / sizeof coeff_table[0]; i++) {
        const coeff_ref *r = &coeff_table[i];
        double *dst = (double *)((char *)&c + r->off);
        if (r->optional) {
            epsil_error tmp = { 0 };
            if (epsil_tir_get(f, r->section, r->key, dst, &tmp) < 0) {
                if (tmp.code == -ENOENT) {
                    *dst = r->def;
                } else {
                    rc = epsil_fail(err, tmp.code, "%s", tmp.msg);
                    goto out;
                }
            }
        } else if ((rc = epsil_tir_get(f, r->section, r->key, dst, err)) < 0) {
            goto out;
        }
    }
    c.file_side = EPSIL_TYRE_LEFT;
    const char *side = epsil_tir_get_str(f, "MODEL", "TYRESIDE");
    if (side) {
        if (strcasecmp(side, "RIGHT") == 0 || strcasecmp(side, "SYMMETRIC") == 0)
            c.file_side = strcasecmp(side, "RIGHT") == 0 ? EPSIL_TYRE_RIGHT : EPSIL_TYRE_LEFT;
        else if (strcasecmp(side, "LEFT") != 0) {
            rc = epsil_fail(err, -EINVAL, "%s: [MODEL] TYRESIDE '%s' (expected LEFT or RIGHT)", path,
                            side);
            goto out;
        }
    }
    rc = check_coeffs(&c, path, err);
    if (rc < 0)
        goto out;
    rc = epsil_tyre_new_coeffs(&c, ret, err);
out:
    epsil_tir_free(f);
    return rc;
}

void epsil_tyre_free(epsil_tyre *t)
{
    free(t);
}

const epsil_tyre_coeffs *epsil_tyre_coeffs_get(const epsil_tyre *t)
{
    return &t->c;
}

void epsil_tyre_coeffs_set(epsil_tyre *t, const epsil_tyre_coeffs *c)
{
    t->c = *c;
}

static double sgn(double x)
{
    return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0);
}

/* the tyre as the file describes it (no mirroring); want_mz = 0: Fy only (the rest zero).
 * Exact identities instead of libm calls: sin(2 atan x) = 2x / (1 + x^2),
 * cos(atan x) = 1 / sqrt(1 + x^2); cos(alpha) once. */
static void eval_file_side(const epsil_tyre_coeffs *c, double alpha, double Fz, double gamma,
                           epsil_tyre_out *o, int want_mz)
{
    memset(o, 0, sizeof *o);
    if (!(Fz > 0))
        return;
    const double Fz0 = c->FNOMIN * c->LFZO;
    const double dfz = (Fz - Fz0) / Fz0;
    const double gy = gamma * c->LGAY, gz = gamma * c->LGAZ;

    const double SHy = (c->PHY1 + c->PHY2 * dfz) * c->LHY + c->PHY3 * gy;
    const double SVy = Fz * ((c->PVY1 + c->PVY2 * dfz) * c->LVY + (c->PVY3 + c->PVY4 * dfz) * gy) * c->LMUY;
    const double ay = alpha + SHy;
    const double Cy = c->PCY1 * c->LCY;
    const double muy = (c->PDY1 + c->PDY2 * dfz) * (1.0 - c->PDY3 * gy * gy) * c->LMUY;
    const double Dy = muy * Fz;
    double Ey = (c->PEY1 + c->PEY2 * dfz) * (1.0 - (c->PEY3 + c->PEY4 * gy) * sgn(ay)) * c->LEY;
    if (Ey > 1.0)
        Ey = 1.0;
    const double xk = Fz / (c->PKY2 * Fz0);
    const double Ky = c->PKY1 * Fz0 * (2.0 * xk / (1.0 + xk * xk)) * (1.0 - c->PKY3 * fabs(gy)) * c->LKY;
    double By = 0.0;
    if (Cy * Dy != 0.0)
        By = Ky / (Cy * Dy);
    const double Bya = By * ay;
    const double Fy = Dy * sin(Cy * atan(Bya - Ey * (Bya - atan(Bya)))) + SVy;
    o->Fy_N = Fy;
    if (!want_mz)
        return;

    /* aligning torque */
    const double ca = cos(alpha);
    const double SHt = c->QHZ1 + c->QHZ2 * dfz + (c->QHZ3 + c->QHZ4 * dfz) * gz;
    const double at = alpha + SHt;
    const double Bt = (c->QBZ1 + c->QBZ2 * dfz + c->QBZ3 * dfz * dfz) * (1.0 + c->QBZ4 * gz + c->QBZ5 * fabs(gz)) *
                      c->LKY / c->LMUY;
    const double Ct = c->QCZ1;
    const double Dt = Fz * (c->QDZ1 + c->QDZ2 * dfz) * (1.0 + c->QDZ3 * gz + c->QDZ4 * gz * gz) * (c->R0 / Fz0) * c->LTR;
    double Et = (c->QEZ1 + c->QEZ2 * dfz + c->QEZ3 * dfz * dfz) *
                (1.0 + (c->QEZ4 + c->QEZ5 * gz) * (2.0 / M_PI) * atan(Bt * Ct * at));
    if (Et > 1.0)
        Et = 1.0;
    const double Bta = Bt * at;
    const double trail = Dt * cos(Ct * atan(Bta - Et * (Bta - atan(Bta)))) * ca;
    const double SHf = SHy + (Ky != 0.0 ? SVy / Ky : 0.0);
    const double ar = alpha + SHf;
    const double Br = c->QBZ9 * c->LKY / c->LMUY + c->QBZ10 * By * Cy;
    const double Dr = Fz * ((c->QDZ6 + c->QDZ7 * dfz) * c->LRES + (c->QDZ8 + c->QDZ9 * dfz) * gz) * c->R0 * c->LMUY;
    const double Bar = Br * ar;
    const double Mzr = Dr / sqrt(1.0 + Bar * Bar) * ca;

    o->trail_m = trail;
    o->Mzr_Nm = Mzr;
    o->Mz_Nm = -trail * Fy + Mzr;
}

void epsil_tyre_eval(const epsil_tyre *t, double alpha_rad, double Fz_N, double gamma_rad,
                     epsil_tyre_side side, epsil_tyre_out *out)
{
    if (side == t->c.file_side) {
        eval_file_side(&t->c, alpha_rad, Fz_N, gamma_rad, out, 1);
    } else {
        eval_file_side(&t->c, -alpha_rad, Fz_N, -gamma_rad, out, 1);
        out->Fy_N = -out->Fy_N;
        out->Mz_Nm = -out->Mz_Nm;
        out->Mzr_Nm = -out->Mzr_Nm;
    }
}

double epsil_tyre_fy(const epsil_tyre *t, double alpha_rad, double Fz_N, epsil_tyre_side side)
{
    epsil_tyre_out o;
    if (side == t->c.file_side) {
        eval_file_side(&t->c, alpha_rad, Fz_N, 0.0, &o, 0);
        return o.Fy_N;
    }
    eval_file_side(&t->c, -alpha_rad, Fz_N, -0.0, &o, 0);
    return -o.Fy_N;
}

double epsil_tyre_cornering_stiffness(const epsil_tyre *t, double Fz_N)
{
    const double h = 1e-5;
    double d = epsil_tyre_fy(t, h, Fz_N, t->c.file_side) - epsil_tyre_fy(t, -h, Fz_N, t->c.file_side);
    return fabs(d / (2 * h));
}
