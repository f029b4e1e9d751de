# CALIBD_SANITIZE=address,undefined  -> ASan + UBSan, aborting on the first UB report
# CALIBD_SANITIZE=thread             -> TSan
if(CALIBD_SANITIZE)
  set(_san "-fsanitize=${CALIBD_SANITIZE}" -fno-omit-frame-pointer)
  if(CALIBD_SANITIZE MATCHES "undefined")
    list(APPEND _san -fno-sanitize-recover=undefined)
  endif()
  add_compile_options(${_san})
  add_link_options(${_san})
  message(STATUS "calibd: building with ${_san}")
endif()
