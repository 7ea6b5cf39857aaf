#include "tools/epsil.h"

#include <stdio.h>
#include <string.h>

typedef struct {
    const char *name;
    int (*fn)(int, char **);
    const char *help;
} command;

static void usage(FILE *f, const command *cmds, size_t n)
{
    fprintf(f, "usage: epsil COMMAND [ARGS...]   (epsil COMMAND --help for its options)\n\n"
               "epsil: steering hardware-in-the-loop bench (build %s)\n\ncommands:\n", EPSIL_BUILD_REV);
    for (size_t i = 0; i < n; i++)
        fprintf(f, "  %-9s %s\n", cmds[i].name, cmds[i].help);
}

int epsil_main(int argc, char **argv)
{
#define EPSIL_ENTRY(name, help) { #name, epsil_cmd_##name, help },
    const command cmds[] = { EPSIL_COMMANDS(EPSIL_ENTRY) };
#undef EPSIL_ENTRY
    const size_t n = sizeof cmds / sizeof cmds[0];
    if (argc < 2 || strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0 ||
        strcmp(argv[1], "help") == 0) {
        usage(argc < 2 ? stderr : stdout, cmds, n);
        return argc < 2 ? 2 : 0;
    }
    if (strcmp(argv[1], "--version") == 0) {
        printf("epsil %s\n", EPSIL_BUILD_REV);
        return 0;
    }
    for (size_t i = 0; i < n; i++) {
        if (strcmp(argv[1], cmds[i].name) == 0) {
            return cmds[i].fn(argc - 1, argv + 1);
        }
    }
    fprintf(stderr, "epsil: unknown command '%s'\n\n", argv[1]);
    usage(stderr, cmds, n);
    return 2;
}
