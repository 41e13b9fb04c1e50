# Element, pipeline and embedding tests of the aamfaceswap GStreamer element (issue 5).
