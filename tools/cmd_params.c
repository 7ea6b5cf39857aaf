#include <stdio.h>
#include <string.h>

#include "core/params.h"
#include "tools/epsil.h"

int epsil_cmd_params(int argc, char **argv)
{
    if (argc >= 2 && strcmp(argv[1], "--help") == 0) {
        printf("usage: epsil params [--defaults] [--markdown] [--check FILE]\n"
               "  (no option)   table of every parameter: section, key (with unit), default, range\n"
               "  --defaults    print a complete default parameter file\n"
               "  --markdown    the table as markdown, one table per section (docs/parameters.md)\n"
               "  --check FILE  validate a parameter file\n");
        return 0;
    }
    epsil_params p;
    epsil_params_defaults(&p);
    if (argc >= 2 && strcmp(argv[1], "--defaults") == 0)
        return epsil_params_write(&p, stdout) ? 1 : 0;
    if (argc >= 2 && strcmp(argv[1], "--markdown") == 0)
        return epsil_params_write_markdown(stdout) ? 1 : 0;
    if (argc >= 3 && strcmp(argv[1], "--check") == 0) {
        epsil_error err = { 0 };
        if (epsil_params_load(&p, argv[2], &err) < 0) {
            fprintf(stderr, "epsil params: %s\n", err.msg);
            return 1;
        }
        printf("%s: ok\n", argv[2]);
        return 0;
    }
    if (argc >= 2) {
        fprintf(stderr, "epsil params: unknown option '%s'\n", argv[1]);
        return 2;
    }
    epsil_params_help(stdout);
    return 0;
}
