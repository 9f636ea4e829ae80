# Writes OUT (a C++ source defining prix::build_git_revision()) from the git revision of SRC at
# build time; "+dirty" when the work tree differs from HEAD, "unknown" outside a git checkout.
# The file is rewritten only when the revision changes, so an unchanged tree rebuilds nothing.
execute_process(COMMAND git -C "${SRC}" rev-parse HEAD OUTPUT_VARIABLE rev OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE rc ERROR_QUIET)
if(NOT rc EQUAL 0 OR rev STREQUAL "")
  set(rev "unknown")
else()
  execute_process(COMMAND git -C "${SRC}" diff --quiet HEAD -- RESULT_VARIABLE dirty ERROR_QUIET)
  if(NOT dirty EQUAL 0)
    set(rev "${rev}+dirty")
  endif()
endif()
set(content "// Generated at build time by cmake/git_revision.cmake: do not edit.\n#include \"prix/core/build_info.h\"\nnamespace prix {\nconst char* build_git_revision() { return \"${rev}\"; }\n}  // namespace prix\n")
if(EXISTS "${OUT}")
  file(READ "${OUT}" old)
else()
  set(old "")
endif()
if(NOT old STREQUAL content)
  file(WRITE "${OUT}" "${content}")
endif()
