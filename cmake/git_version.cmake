# Writes the git description of the source tree into a generated source (pvm::git_version()). Run at
# every build (the pvm_git_version target), not only at configure time, so that the code version that
# `pvm --version` prints and that every snapshot records is the tree's at build time. configure_file
# leaves the output untouched when its text is unchanged, so an unchanged tree recompiles nothing.
# Inputs: SRC (the .in template), DST (the generated file), DIR (the source tree).
execute_process(COMMAND git describe --always --dirty --tags
                WORKING_DIRECTORY ${DIR} OUTPUT_VARIABLE PVM_GIT_VERSION
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT PVM_GIT_VERSION)
  set(PVM_GIT_VERSION "unknown")
endif()
configure_file(${SRC} ${DST} @ONLY)
