/* Seeded mutation fuzzing of the parsers at the project's file boundaries: parameter INI files,
 * CSV run files and Magic Formula .tir files. Each mutated input must either parse or fail with
 * a negative errno and a message; never crash (the suite also runs under ASan/UBSan). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "core/params.h"
#include "io/runfile.h"
#include "model/tyre.h"

#define ITERATIONS 1500

static uint64_t rng_state;
static uint64_t rnd(void)
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = malloc((size_t)n + 1);
    assert_non_null(buf);
    assert_int_equal(fread(buf, 1, (size_t)n, f), (size_t)n);
    fclose(f);
    *len = (size_t)n;
    return buf;
}

/* one random edit: flip a byte, insert junk, delete a span, duplicate a line, truncate, or
 * replace a number with an extreme one */
static size_t mutate(char *buf, size_t len, size_t cap)
{
    static const char *const junk[] = { "nan", "inf", "-1e309", "[", "]", "=", "\n", ",", "#",
                                        "\"", "$", "1e-320", "\r\n", "  ", "\xff\xfe", "0x10" };
    switch (rnd() % 6) {
    case 0:
        if (len)
            buf[rnd() % len] = (char)(rnd() & 0xff);
        break;
    case 1: {
        const char *j = junk[rnd() % (sizeof junk / sizeof junk[0])];
        size_t jl = strlen(j), at = len ? rnd() % len : 0;
        if (len + jl < cap) {
            memmove(buf + at + jl, buf + at, len - at);
            memcpy(buf + at, j, jl);
            len += jl;
        }
        break;
    }
    case 2:
        if (len > 2) {
            size_t at = rnd() % len, n = 1 + rnd() % 40;
            if (at + n > len)
                n = len - at;
            memmove(buf + at, buf + at + n, len - at - n);
            len -= n;
        }
        break;
    case 3: {
        if (!len)
            break;
        size_t at = rnd() % len, e = at;
        while (e < len && buf[e] != '\n')
            e++;
        size_t n = e - at + (e < len);
        if (len + n < cap) {
            memmove(buf + at + n, buf + at, len - at);
            len += n;
        }
        break;
    }
    case 4:
        len = len ? rnd() % len : 0;
        break;
    default:
        for (size_t i = 0; i < len; i++) {
            if (buf[i] >= '0' && buf[i] <= '9' && rnd() % 8 == 0) {
                buf[i] = (char)('0' + rnd() % 10);
                break;
            }
        }
    }
    return len;
}

typedef int (*parse_fn)(const char *path, epsil_error *err);

static void fuzz(const char *seed_path, const char *suffix, parse_fn parse, uint64_t seed)
{
    size_t len0;
    char *orig = slurp(seed_path, &len0);
    const size_t cap = len0 + 4096;
    char *buf = malloc(cap);
    char path[256];
    snprintf(path, sizeof path, "/tmp/epsil_fuzz_%d%s", (int)getpid(), suffix);
    rng_state = seed;
    int ok = 0, failed = 0;
    for (int it = 0; it < ITERATIONS; it++) {
        memcpy(buf, orig, len0);
        size_t len = len0;
        int edits = 1 + (int)(rnd() % 4);
        for (int e = 0; e < edits; e++)
            len = mutate(buf, len, cap);
        FILE *f = fopen(path, "wb");
        assert_non_null(f);
        fwrite(buf, 1, len, f);
        fclose(f);
        epsil_error err = { 0 };
        int rc = parse(path, &err);
        if (rc == 0) {
            ok++;
        } else {
            assert_true(rc < 0);
            assert_true(err.msg[0] != '\0'); /* every failure says why */
            failed++;
        }
    }
    unlink(path);
    print_message("%s: %d parsed, %d rejected with a message\n", seed_path, ok, failed);
    assert_true(failed > 0);
    free(buf);
    free(orig);
}

static int parse_ini(const char *path, epsil_error *err)
{
    epsil_params p;
    epsil_params_defaults(&p);
    return epsil_params_load(&p, path, err);
}

static int parse_csv(const char *path, epsil_error *err)
{
    epsil_run_table *t = NULL;
    int rc = epsil_run_read(path, &t, err);
    if (rc == 0)
        rc = epsil_run_validate(t, NULL, err);
    epsil_run_table_free(t);
    return rc;
}

static int parse_tir(const char *path, epsil_error *err)
{
    epsil_tyre *t = NULL;
    int rc = epsil_tyre_load(path, &t, err);
    epsil_tyre_free(t);
    return rc;
}

static void fuzz_ini(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    const char *path = "/tmp/epsil_fuzz_seed.ini";
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    epsil_params_write(&p, f);
    fclose(f);
    fuzz(path, ".ini", parse_ini, 1);
    unlink(path);
}

static void fuzz_csv(void **state)
{
    (void)state;
    epsil_run_table *t = epsil_run_table_new();
    epsil_error err = { 0 };
    for (const char *const *c = epsil_run_required_columns; *c; c++)
        assert_true(epsil_run_table_add_column(t, *c, &err) >= 0);
    double row[16] = { 0 };
    for (int r = 0; r < 200; r++) {
        for (size_t c = 0; c < t->ncols; c++)
            row[c] = c == 0 ? r * 1e-3 : 0.1 * (double)(r % 17) - (double)c;
        assert_int_equal(epsil_run_table_append_row(t, row, &err), 0);
    }
    epsil_run_table_set_meta(t, "manoeuvre", "weave60", &err);
    const char *path = "/tmp/epsil_fuzz_seed.csv";
    assert_int_equal(epsil_run_write_csv(t, path, &err), 0);
    epsil_run_table_free(t);
    fuzz(path, ".csv", parse_csv, 2);
    unlink(path);
}

static void fuzz_tir(void **state)
{
    (void)state;
    char path[512];
    const char *root = getenv("EPSIL_SOURCE_ROOT");
    snprintf(path, sizeof path, "%s/data/tires/Sedan_Pac02Tire.tir", root ? root : EPSIL_SOURCE_ROOT);
    fuzz(path, ".tir", parse_tir, 3);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(fuzz_ini),
        cmocka_unit_test(fuzz_csv),
        cmocka_unit_test(fuzz_tir),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
