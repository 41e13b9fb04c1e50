/* aamfaceswap: face swap and expression transfer with Active Appearance Models.
 *
 * This library is free software; you can redistribute it and/or modify it
 * under the terms of the GNU Lesser General Public License as published by
 * the Free Software Foundation; either version 2.1 of the License, or (at
 * your option) any later version.
 */
#ifndef __GST_AAM_FACE_SWAP_H__
#define __GST_AAM_FACE_SWAP_H__

#include <gst/gst.h>
#include <gst/video/video.h>
#include <gst/video/gstvideofilter.h>

G_BEGIN_DECLS

#define GST_TYPE_AAM_FACE_SWAP (gst_aam_face_swap_get_type ())
G_DECLARE_FINAL_TYPE (GstAamFaceSwap, gst_aam_face_swap, GST, AAM_FACE_SWAP,
    GstVideoFilter)

/**
 * GstAamFaceSwapMode:
 * @GST_AAM_FACE_SWAP_MODE_FACE_SWAP: the target's face, wearing the tracked
 *     expression, replaces the tracked face
 * @GST_AAM_FACE_SWAP_MODE_EXPRESSION_TRANSFER: every frame shows the
 *     target-scene image with the tracked expression on its face
 * @GST_AAM_FACE_SWAP_MODE_TRACK: only draws the tracked landmarks
 */
typedef enum
{
  GST_AAM_FACE_SWAP_MODE_FACE_SWAP,
  GST_AAM_FACE_SWAP_MODE_EXPRESSION_TRANSFER,
  GST_AAM_FACE_SWAP_MODE_TRACK,
} GstAamFaceSwapMode;

#define GST_TYPE_AAM_FACE_SWAP_MODE (gst_aam_face_swap_mode_get_type ())
GType gst_aam_face_swap_mode_get_type (void);

/**
 * GstAamFaceSwapConceal:
 * @GST_AAM_FACE_SWAP_CONCEAL_NONE: faces that are not swapped are shown
 * @GST_AAM_FACE_SWAP_CONCEAL_BLUR: they are blurred
 * @GST_AAM_FACE_SWAP_CONCEAL_PIXELATE: they are pixelated
 */
typedef enum
{
  GST_AAM_FACE_SWAP_CONCEAL_NONE,
  GST_AAM_FACE_SWAP_CONCEAL_BLUR,
  GST_AAM_FACE_SWAP_CONCEAL_PIXELATE,
} GstAamFaceSwapConceal;

#define GST_TYPE_AAM_FACE_SWAP_CONCEAL (gst_aam_face_swap_conceal_get_type ())
GType gst_aam_face_swap_conceal_get_type (void);

/**
 * GstAamFaceSwapDetection:
 * @GST_AAM_FACE_SWAP_DETECTION_AUTO: in the background for a live source,
 *     in the streaming thread otherwise
 * @GST_AAM_FACE_SWAP_DETECTION_BACKGROUND: the face detector runs in a
 *     thread of its own; frames never wait for it
 * @GST_AAM_FACE_SWAP_DETECTION_SYNCHRONOUS: it runs in the streaming thread
 *     (the same output every run; frames wait for it)
 */
typedef enum
{
  GST_AAM_FACE_SWAP_DETECTION_AUTO,
  GST_AAM_FACE_SWAP_DETECTION_BACKGROUND,
  GST_AAM_FACE_SWAP_DETECTION_SYNCHRONOUS,
} GstAamFaceSwapDetection;

#define GST_TYPE_AAM_FACE_SWAP_DETECTION (gst_aam_face_swap_detection_get_type ())
GType gst_aam_face_swap_detection_get_type (void);

GST_ELEMENT_REGISTER_DECLARE (aamfaceswap);

G_END_DECLS

#endif /* __GST_AAM_FACE_SWAP_H__ */
