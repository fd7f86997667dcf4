# Per-target build options for furrow's own compiled code (no global flags).
#   furrow_target_options(<target>)  warnings, C++20 and, if FURROW_SANITIZE is set, sanitizers.
function(furrow_target_options target)
  target_compile_features(${target} PRIVATE cxx_std_20)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wno-deprecated-enum-enum-conversion)
  if(FURROW_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=${FURROW_SANITIZE} -fno-omit-frame-pointer
                                             -fno-sanitize-recover=all)
    target_link_options(${target} PRIVATE -fsanitize=${FURROW_SANITIZE})
  endif()
endfunction()
