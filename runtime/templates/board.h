/* board.h: the two things an example needs from its platform (from runtime/templates/board.h).
 * board_host.c implements them with stdio; board_mps2.c with Arm semihosting, so the
 * firmware links no stdio (newlib's printf would pull in malloc). */
#ifndef BOARD_H
#define BOARD_H

void board_puts(const char *s);   /* write a NUL-terminated string to the console */
void board_exit(int code);        /* end the program: 0 = success */

#endif /* BOARD_H */
