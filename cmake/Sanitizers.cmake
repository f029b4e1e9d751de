# CALIBD_SANITIZE=address,undefined  -> ASan + UBSan, aborting on the first UB report
# CALIBD_SANITIZE=thread             -> TSan
if(CALIBD_SANITIZE)
  set(_san "-fsanitize=${CALIBD_SANITIZE}" -fno-omit-frame-pointer)
  if(CALIBD_SANITIZE MATCHES "undefined")
    list(APPEND _san -fno-sanitize-recover=undefined)
  endif()
  add_compile_options(${_san})
  # GCC 12 with the sanitizers' instrumentation at -O1 reports -Wmaybe-uninitialized
  # inside libstdc++'s std::regex and std::function (the state copies in
  # regex_automaton.h): false positives GCC's manual warns of for -fsanitize builds.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    add_compile_options(-Wno-maybe-uninitialized)
  endif()
  add_link_options(${_san})
  message(STATUS "calibd: building with ${_san}")
endif()
