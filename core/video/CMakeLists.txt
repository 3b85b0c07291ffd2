# aro_video: MP4 export (FFmpeg, linked PRIVATE: no FFmpeg header leaves
# this folder) and PNG files (libpng).
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARO_FFMPEG REQUIRED IMPORTED_TARGET libavcodec libavformat libavutil libswscale)
find_package(PNG REQUIRED)

add_library(aro_video STATIC
  image.cc
  video_writer.cc
)
target_include_directories(aro_video PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_video PUBLIC aro_common PRIVATE PkgConfig::ARO_FFMPEG PNG::PNG)
target_compile_options(aro_video PRIVATE -Wall -Wextra)
