// The aamtool subcommands. Each returns the process exit status.
#pragma once

namespace aamtool {

int cmd_train(int argc, char** argv);
int cmd_enroll(int argc, char** argv);
int cmd_inspect(int argc, char** argv);
int cmd_track(int argc, char** argv);
int cmd_eval(int argc, char** argv);
int cmd_swap(int argc, char** argv);
int cmd_montage(int argc, char** argv);

}  // namespace aamtool
