# Reliability tests: kill -9 during journal appends and saves, a full and a
# read-only state directory (label `faults`), and a short soak (label `soak`).
# They run calibd for real; the mount tests skip (77) where mounting is not permitted.

find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND AND TARGET calibd)
  set(FAULTS_PY ${CMAKE_CURRENT_SOURCE_DIR}/faults.py)
  set(FAULTS_ARGS --calibd $<TARGET_FILE:calibd> --data ${CALIBD_TEST_DATA}/opencv-left)
  set(CALIBD_FAULT_ROUNDS 30 CACHE STRING "kill -9 rounds of the faults_kill9 test")

  add_test(NAME faults_kill9 COMMAND ${Python3_EXECUTABLE} ${FAULTS_PY} ${FAULTS_ARGS}
                                     kill9 --rounds ${CALIBD_FAULT_ROUNDS})
  set_tests_properties(faults_kill9 PROPERTIES LABELS faults TIMEOUT 900 COST 300) # long: started early

  foreach(t disk-full read-only)
    string(REPLACE "-" "_" name ${t})
    add_test(NAME faults_${name} COMMAND ${Python3_EXECUTABLE} ${FAULTS_PY} ${FAULTS_ARGS} ${t})
    set_tests_properties(faults_${name} PROPERTIES LABELS faults TIMEOUT 300 SKIP_RETURN_CODE 77)
  endforeach()

  add_test(NAME soak_short COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/soak.py ${FAULTS_ARGS}
                                   --seconds 60 --sample 3)
  set_tests_properties(soak_short PROPERTIES LABELS soak TIMEOUT 300 COST 100)
endif()
