#include "tools/epsil.h"

int main(int argc, char **argv) { return epsil_main(argc, argv); }
