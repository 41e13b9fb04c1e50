#!/usr/bin/python3
"""Embedding aamfaceswap in a Python application: builds a pipeline, changes
alpha while it plays, and prints the element's per-frame messages.

    /usr/bin/python3 embed.py [IMAGE]

IMAGE is a photo with a face, frozen into a two-second video; without it a
test pattern plays (no face: every message says tracked=no). Needs Debian's
python3-gst-1.0 (run it with /usr/bin/python3).
"""
import sys

import gi

gi.require_version("Gst", "1.0")
from gi.repository import GLib, Gst  # noqa: E402


def main():
    Gst.init(None)
    # fakesink sync=true plays in real time (25 frames a second).
    if len(sys.argv) > 1:
        pipeline = Gst.parse_launch(
            "filesrc name=file ! decodebin ! videoconvert ! imagefreeze num-buffers=50 "
            "! aamfaceswap name=swap ! fakesink sync=true")
        pipeline.get_by_name("file").set_property("location", sys.argv[1])
    else:
        pipeline = Gst.parse_launch(
            "videotestsrc num-buffers=50 ! aamfaceswap name=swap ! fakesink sync=true")
    swap = pipeline.get_by_name("swap")
    loop = GLib.MainLoop()
    state = {"frames": 0, "status": 0}

    def on_message(bus, message):
        if message.type == Gst.MessageType.ELEMENT:
            s = message.get_structure()
            if s.get_name() != "aamfaceswap":
                return
            landmarks = s.get_value("landmarks")  # x0, y0, x1, y1, ... in pixels
            line = "frame %.3f s: tracked=%s quality=%.2f alpha=%.2f landmarks=%d" % (
                s.get_value("timestamp") / Gst.SECOND,
                "yes" if s.get_value("tracked") else "no",
                s.get_value("quality"), s.get_value("alpha"), len(landmarks) // 2)
            if len(landmarks) > 61:  # iBUG 68 point 30: the tip of the nose
                line += " nose=(%.1f, %.1f)" % (landmarks[60], landmarks[61])
            print(line, flush=True)
            state["frames"] += 1
            if state["frames"] == 25:
                # Any thread may set properties while the pipeline plays: the
                # element makes the next frame with the new value.
                swap.set_property("alpha", 0.9)
                print("alpha set to 0.90 while playing", flush=True)
        elif message.type == Gst.MessageType.ERROR:
            error, _ = message.parse_error()
            print("error: %s" % error.message, file=sys.stderr)
            state["status"] = 1
            loop.quit()
        elif message.type == Gst.MessageType.EOS:
            loop.quit()

    bus = pipeline.get_bus()
    bus.add_signal_watch()
    bus.connect("message", on_message)
    if pipeline.set_state(Gst.State.PLAYING) == Gst.StateChangeReturn.FAILURE:
        # The error message (a model that cannot be loaded, say) is on the bus.
        state["status"] = 1
        while GLib.MainContext.default().iteration(False):
            pass
    else:
        loop.run()
    pipeline.set_state(Gst.State.NULL)
    bus.remove_signal_watch()
    return state["status"]


if __name__ == "__main__":
    sys.exit(main())
