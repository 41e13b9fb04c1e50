# The GStreamer plugin (issue 5).
