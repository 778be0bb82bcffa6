# Run at every build (cmake -P): writes the commit of the checkout into OUT (build/bin/
# l2f-build-commit), touching it only when the text changes. The programs read it at run time
# (l2f/version.hpp), so a new commit rebuilds nothing. -DSOURCE_DIR=<checkout> -DOUT=<file>
execute_process(COMMAND git -C ${SOURCE_DIR} rev-parse --short=12 HEAD
                OUTPUT_VARIABLE commit OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rc)
if(NOT rc EQUAL 0 OR commit STREQUAL "")
  set(commit "unknown")
else()
  execute_process(COMMAND git -C ${SOURCE_DIR} status --porcelain --untracked-files=no
                  OUTPUT_VARIABLE dirty OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(NOT dirty STREQUAL "")
    set(commit "${commit}-modified")
  endif()
endif()
if(EXISTS ${OUT})
  file(READ ${OUT} old)
else()
  set(old "")
endif()
if(NOT old STREQUAL "${commit}\n")
  file(WRITE ${OUT} "${commit}\n")
endif()
