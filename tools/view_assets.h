/* The page's files, embedded into rf-view at build time (tools/rf-view/,
 * turned into C arrays by tools/rf-view/embed.py). */
#ifndef RF_TOOLS_VIEW_ASSETS_H
#define RF_TOOLS_VIEW_ASSETS_H

#include <stddef.h>

typedef struct view_asset {
  const char *path;          /* "/", "/view.js", ... */
  const char *type;          /* Content-Type */
  const unsigned char *data;
  size_t size;
} view_asset;

/* Ends with an entry whose path is NULL. */
extern const view_asset view_assets[];

#endif
