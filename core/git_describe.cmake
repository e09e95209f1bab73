# Run at every build by the valverl_git_describe target: writes OUT with the tree's
# `git describe`, touching it only when that changed (so nothing recompiles otherwise).
execute_process(COMMAND git describe --always --dirty --tags
  WORKING_DIRECTORY ${SRC} OUTPUT_VARIABLE describe OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT describe)
  set(describe "unknown")
endif()
file(CONFIGURE OUTPUT ${OUT} CONTENT
  "#include \"core/version.h\"\nconst char* valverl::git_describe() { return \"${describe}\"; }\n" @ONLY)
