/* What the tools share about their files: one-line messages whatever a
 * file name holds, the identity of a path (is an output the same file as an
 * input?), and clean-up on SIGINT / SIGTERM. */
#ifndef RF_TOOLS_PATHS_H
#define RF_TOOLS_PATHS_H

#include <stdio.h>
#include <sys/types.h>

/* Print "PROG: LINE\n" on f with every control character of line escaped
 * (\n, \t, \r, \xHH), so a file name cannot forge a second line. */
void rf_tool_print(FILE *f, const char *prog, const char *line);

/* A path's identity: the file's device and inode when it exists, else its
 * directory's and its name, so two names of one file (links, "./x", a
 * symlink) and two spellings of a file not yet made compare equal. */
typedef struct rf_tool_id {
  dev_t dev;
  ino_t ino;
  int named;        /* the file does not exist: name is its last component */
  char name[256];
  int known;        /* 0: neither it nor its directory could be looked at, or it
                     * is a device or FIFO (written in place: never the same) */
} rf_tool_id;

void rf_tool_path_id(const char *path, rf_tool_id *id);
/* 1 if both are known and the same file. */
int rf_tool_same_id(const rf_tool_id *a, const rf_tool_id *b);
int rf_tool_same_file(const char *a, const char *b);

/* On SIGINT, SIGTERM, SIGHUP or SIGPIPE: remove the library's temporaries
 * (rf_output_remove_temporaries), call extra (async-signal-safe; may be
 * NULL), then die of the signal as if not handled. */
void rf_tool_cleanup_on_signals(void (*extra)(void));

#endif
