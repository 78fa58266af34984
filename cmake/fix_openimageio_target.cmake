# Debian bookworm's OpenImageIO 2.4 CMake package lists /usr/include/opencv4 among the imported
# target's include directories although libopenimageio-dev does not depend on OpenCV (only the
# OpenCV plugin needs it). CMake refuses non-existent include paths of imported targets, so
# drop the ones that are missing instead of pulling in all of OpenCV.
foreach(oiio_target OpenImageIO::OpenImageIO OpenImageIO::OpenImageIO_Util)
  if(TARGET ${oiio_target})
    get_target_property(oiio_includes ${oiio_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(oiio_includes)
      set(existing_includes "")
      foreach(dir IN LISTS oiio_includes)
        if(EXISTS "${dir}")
          list(APPEND existing_includes "${dir}")
        endif()
      endforeach()
      set_target_properties(${oiio_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES
                                                      "${existing_includes}")
    endif()
  endif()
endforeach()
