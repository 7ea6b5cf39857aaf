/* The recording's meaning beside the topics (io/recording_h5.h): typed parameters, the flat
 * ServiceStatus, the events table's type. */
#include <ctype.h>
#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "io/recording_priv.h"
#include "io/runfile.h"

/* ---- /params ------------------------------------------------------------------------------ */

static char *strip(char *s)
{
    while (isspace((unsigned char)*s))
        s++;
    char *e = s + strlen(s);
    while (e > s && isspace((unsigned char)e[-1]))
        *--e = 0;
    return s;
}

static hid_t section_group(hid_t params, const char *name)
{
    if (H5Lexists(params, name, H5P_DEFAULT) > 0)
        return H5Gopen2(params, name, H5P_DEFAULT);
    return H5Gcreate2(params, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
}

static int param_attr(hid_t g, const char *key, const char *val)
{
    char *end;
    double v = strtod(val, &end);
    int rc = *val && end != val && *end == 0 ? epsil_rec_attr_num(g, key, H5T_NATIVE_DOUBLE, &v)
                                             : epsil_rec_attr_string(g, key, val);
    char uname[160], unit[32];
    snprintf(uname, sizeof uname, "unit.%s", key);
    if (rc == 0)
        rc = epsil_rec_attr_string(g, uname, epsil_unit_of(key, unit, sizeof unit));
    return rc;
}

int epsil_rec_write_params(hid_t file, const char *ini)
{
    if (!ini || !*ini)
        return 0;
    char *text = strdup(ini);
    if (!text)
        return -ENOMEM;
    hid_t params = H5Lexists(file, "params", H5P_DEFAULT) > 0 ? H5Gopen2(file, "params", H5P_DEFAULT)
                                                              : H5Gcreate2(file, "params", H5P_DEFAULT, H5P_DEFAULT,
                                                                           H5P_DEFAULT);
    int rc = params < 0 ? -EIO : 0;
    hid_t g = -1;
    char *save = NULL;
    for (char *line = strtok_r(text, "\n", &save); line && rc == 0; line = strtok_r(NULL, "\n", &save)) {
        char *l = strip(line);
        if (*l == 0 || *l == ';' || *l == '#')
            continue;
        if (*l == '[') {
            char *e = strchr(l, ']');
            if (!e)
                continue;
            *e = 0;
            if (g >= 0)
                H5Gclose(g);
            g = section_group(params, strip(l + 1));
            rc = g < 0 ? -EIO : 0;
            continue;
        }
        char *eq = strchr(l, '=');
        if (!eq || g < 0)
            continue;
        *eq = 0;
        char *key = strip(l), *val = strip(eq + 1);
        char *c = strstr(val, " ;");   /* an inline comment */
        if (c)
            *c = 0;
        if (*key)
            rc = param_attr(g, key, strip(val));
    }
    if (g >= 0)
        H5Gclose(g);
    if (params >= 0)
        H5Gclose(params);
    free(text);
    return rc;
}

/* ---- ServiceStatus flat ------------------------------------------------------------------- */

hid_t epsil_rec_status_input_type(void)
{
    typedef epsil_rec_status_input_row R;
    hid_t t = H5Tcreate(H5T_COMPOUND, sizeof(R));
    hid_t s32 = H5Tcopy(H5T_C_S1);
    H5Tset_size(s32, sizeof(((R *)0)->service));
    H5Tinsert(t, "service", offsetof(R, service), s32);
    H5Tclose(s32);
    H5Tinsert(t, "instance", offsetof(R, instance), H5T_NATIVE_UINT8);
    H5Tinsert(t, "seq", offsetof(R, seq), H5T_NATIVE_UINT64);
    H5Tinsert(t, "t_source_ns", offsetof(R, t_source_ns), H5T_NATIVE_INT64);
    H5Tinsert(t, "cycles", offsetof(R, cycles), H5T_NATIVE_UINT64);
    H5Tinsert(t, "state", offsetof(R, state), H5T_NATIVE_UINT8);
    H5Tinsert(t, "input", offsetof(R, input), H5T_NATIVE_UINT32);
    const epsil_type_info *in = epsil_idl_type_find("InputStatus");
    for (size_t i = 0; in && i < in->n_fields; i++) {
        const epsil_field *f = &in->fields[i];
        hid_t m = f->kind == EPSIL_FIELD_STR ? H5Tcopy(H5T_C_S1)
                  : f->kind == EPSIL_FIELD_F64 ? H5Tcopy(H5T_NATIVE_DOUBLE)
                  : f->kind == EPSIL_FIELD_U32 ? H5Tcopy(H5T_NATIVE_UINT32)
                  : f->kind == EPSIL_FIELD_U8  ? H5Tcopy(H5T_NATIVE_UINT8)
                  : f->kind == EPSIL_FIELD_I64 ? H5Tcopy(H5T_NATIVE_INT64)
                                               : H5Tcopy(H5T_NATIVE_UINT64);
        if (f->kind == EPSIL_FIELD_STR)
            H5Tset_size(m, f->size);
        /* "topic" of the input: input_topic, apart from the row's own columns */
        char name[64];
        snprintf(name, sizeof name, "%s%s", strcmp(f->name, "topic") == 0 ? "input_" : "", f->name);
        H5Tinsert(t, name, offsetof(R, in) + f->offset, m);
        H5Tclose(m);
    }
    return t;
}

size_t epsil_rec_status_flatten(const epsil_ServiceStatus *st, size_t n, epsil_rec_status_input_row *out)
{
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        const epsil_ServiceStatus *s = &st[i];
        uint32_t ni = s->n_inputs < epsil_STATUS_MAX_INPUTS ? s->n_inputs : epsil_STATUS_MAX_INPUTS;
        for (uint32_t j = 0; j < ni; j++, k++) {
            epsil_rec_status_input_row *r = &out[k];
            memset(r, 0, sizeof *r);
            memcpy(r->service, s->service, sizeof r->service);
            r->service[sizeof r->service - 1] = 0;
            r->instance = s->instance;
            r->seq = s->seq;
            r->t_source_ns = s->t_source_ns;
            r->cycles = s->cycles;
            r->state = s->state;
            r->input = j;
            r->in = s->inputs[j];
        }
    }
    return k;
}

/* ---- /events ------------------------------------------------------------------------------ */

hid_t epsil_rec_event_type(void)
{
    typedef epsil_rec_event E;
    hid_t t = H5Tcreate(H5T_COMPOUND, sizeof(E));
    H5Tinsert(t, "t_source_ns", offsetof(E, t_source_ns), H5T_NATIVE_INT64);
    H5Tinsert(t, "t_receive_ns", offsetof(E, t_receive_ns), H5T_NATIVE_INT64);
    H5Tinsert(t, "cycle", offsetof(E, cycle), H5T_NATIVE_UINT64);
    H5Tinsert(t, "from_state", offsetof(E, from_state), H5T_NATIVE_INT32);
    H5Tinsert(t, "to_state", offsetof(E, to_state), H5T_NATIVE_INT32);
    H5Tinsert(t, "instance", offsetof(E, instance), H5T_NATIVE_UINT8);
    const struct {
        const char *name;
        size_t off, size;
    } str[] = { { "kind", offsetof(E, kind), sizeof(((E *)0)->kind) },
                { "service", offsetof(E, service), sizeof(((E *)0)->service) },
                { "manoeuvre", offsetof(E, manoeuvre), sizeof(((E *)0)->manoeuvre) },
                { "input", offsetof(E, input), sizeof(((E *)0)->input) } };
    for (size_t i = 0; i < sizeof str / sizeof str[0]; i++) {
        hid_t s = H5Tcopy(H5T_C_S1);
        H5Tset_size(s, str[i].size);
        H5Tinsert(t, str[i].name, str[i].off, s);
        H5Tclose(s);
    }
    return t;
}
