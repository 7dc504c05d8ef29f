/* board_host.c: board.h for a host build (stdio). From runtime/templates/board_host.c. */
#include <stdio.h>
#include <stdlib.h>

#include "board.h"

void board_puts(const char *s)
{
    fputs(s, stdout);
}

void board_exit(int code)
{
    fflush(stdout);
    exit(code);
}
