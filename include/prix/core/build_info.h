// Facts fixed when the binary was built (not read from the working directory at run time).
#pragma once

namespace prix {

// The git revision of the source tree the binary was built from (40 hex digits, "+dirty" when
// the tree had uncommitted changes, "unknown" outside a git checkout). Written into every
// checkpoint, anchor file and report.
const char* build_git_revision();

}  // namespace prix
