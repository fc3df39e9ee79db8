/* C ABI between mct_imageio (the host, capture/imageio/image_io.cc) and an image I/O plugin
 * (capture/imageio/plugin/). The plugin exports mct_imageio_plugin(), returning a static table
 * whose abi_version the host checks against MCT_IMAGEIO_ABI_VERSION on load. Plain C types only:
 * images cross as (rows, cols, OpenCV type, step, data); no exception crosses the boundary, a
 * failing call returns MCT_IMAGEIO_ERROR with a NUL-terminated message in err[err_size]. */
#ifndef MCT_CAPTURE_IMAGEIO_IMAGEIO_ABI_H_
#define MCT_CAPTURE_IMAGEIO_IMAGEIO_ABI_H_

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* 2: decode_image (in-memory JPEG/PNG, e.g. a V4L2 MJPEG frame). */
#define MCT_IMAGEIO_ABI_VERSION 2u
#define MCT_IMAGEIO_ENTRY_POINT "mct_imageio_plugin"

enum {
  MCT_IMAGEIO_OK = 0,
  MCT_IMAGEIO_ERROR = -1,
  MCT_IMAGEIO_END = 1 /* video_read: no more frames */
};

/* Pixel layout asked of a decoder. */
enum { MCT_IMAGEIO_GRAY = 0, MCT_IMAGEIO_BGR = 1 };

/* Host-side allocation of a decoded image: returns a buffer of rows x cols pixels of OpenCV
 * type cv_type and sets *step (bytes per row); NULL on failure. The plugin copies into it. */
typedef unsigned char* (*MctImageioAlloc)(void* ctx, int rows, int cols, int cv_type, size_t* step);

typedef struct MctImageioVideo MctImageioVideo; /* opaque, owned by the plugin */

typedef struct MctImageioPluginTable {
  uint32_t abi_version; /* MCT_IMAGEIO_ABI_VERSION */
  uint32_t table_size;  /* sizeof(MctImageioPluginTable) as the plugin was built */
  const char* description;
  /* Decodes the image file at path into alloc's buffer (pixel: MCT_IMAGEIO_GRAY/BGR). */
  int (*read_image)(const char* path, int pixel, MctImageioAlloc alloc, void* ctx, char* err,
                    size_t err_size);
  /* Encodes rows x cols of cv_type (8-bit 1/3/4 channels, 16-bit...) at path; the format
   * follows the extension. */
  int (*write_image)(const char* path, int rows, int cols, int cv_type, size_t step,
                     const unsigned char* data, char* err, size_t err_size);
  /* Opens a video file; NULL with err set on failure. */
  MctImageioVideo* (*video_open)(const char* path, char* err, size_t err_size);
  /* Frame count (< 0 unknown) and frames per second (<= 0 unknown) from the container. */
  void (*video_info)(MctImageioVideo* video, int64_t* frame_count, double* fps);
  /* Decodes the next frame: MCT_IMAGEIO_OK, MCT_IMAGEIO_END or MCT_IMAGEIO_ERROR. */
  int (*video_read)(MctImageioVideo* video, int pixel, MctImageioAlloc alloc, void* ctx, char* err,
                    size_t err_size);
  void (*video_close)(MctImageioVideo* video);
  /* Decodes an encoded image held in memory (JPEG, PNG, ...) into alloc's buffer. */
  int (*decode_image)(const unsigned char* data, size_t size, int pixel, MctImageioAlloc alloc,
                      void* ctx, char* err, size_t err_size);
} MctImageioPluginTable;

typedef const MctImageioPluginTable* (*MctImageioEntryPoint)(void);

#ifdef __cplusplus
}
#endif

#endif /* MCT_CAPTURE_IMAGEIO_IMAGEIO_ABI_H_ */
