# io: everything that crosses the RSU's boundary. Inputs (signal controller,
# track feeds) and outputs (V2X payloads) are separate libraries.
foreach(sub net signal payload tracks inspect)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt")
    add_subdirectory(${sub})
  endif()
endforeach()
