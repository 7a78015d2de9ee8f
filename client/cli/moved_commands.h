// `dtfcn train --data DIR ...` (local cross-validation) and `dtfcn eval`
// moved to dtfcn-trainer, so that this tool needs no LibTorch. For one
// release the old spellings still work: their arguments go unchanged to
// `dtfcn-trainer train|eval`, after a note naming the new command.
#ifndef DTFCN_CLIENT_CLI_MOVED_COMMANDS_H_
#define DTFCN_CLIENT_CLI_MOVED_COMMANDS_H_

namespace dtfcn::cli {

// `dtfcn eval ...`, or `dtfcn train ...` without submit/watch/list/cancel.
bool IsMovedTrainerCommand(int argc, char** argv);

// Runs dtfcn-trainer in this process's place (beside this binary, in the
// build tree, or on PATH); returns an exit code only if that fails.
int RunMovedTrainerCommand(int argc, char** argv);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_MOVED_COMMANDS_H_
