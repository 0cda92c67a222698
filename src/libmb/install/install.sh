#!/bin/sh
# `make libmb PREFIX=DIR` (Makefile): install libmb's archive, its headers, the pkg-config file and the
# CMake package under PREFIX (docs/c-interface.md).
#
#   sh install.sh PREFIX VERSION TARGET ARCHIVE HEADER...
#
# Every path is one quoted word, so a PREFIX with spaces, ; & | $ # or non-ASCII letters is a folder
# like any other. Refused, before anything is installed: an empty PREFIX; one with a quote, a
# backslash or a line break, which the pkg-config file could not carry (pkg-config reads its
# Cflags and Libs as shell words); and a folder where one of the files is to go. The .pc file and
# the CMake package name no path: both find the prefix from where they are (pkg-config's
# ${pcfiledir}, CMake's CMAKE_CURRENT_LIST_DIR), so they hold for any prefix and survive a move.
set -eu
here=$(dirname "$0")
prefix=$1 version=$2 target=$3 archive=$4
shift 4
line='
'
refuse() {
    echo "make libmb: $1" >&2
    exit 2
}
case $prefix in
'') refuse "PREFIX is empty: make libmb PREFIX=DIR" ;;
*[\'\"\\]* | *"$line"*) refuse "PREFIX '$prefix' has a quote, a backslash or a line break, which pkg-config cannot read in motionbase.pc: choose another folder" ;;
-*) prefix=./$prefix ;; # not an option to install
esac
lib=$prefix/lib
include=$prefix/include/motionbase
cmake=$lib/cmake/motionbase
for file in "$lib/libmb.a" "$lib/pkgconfig/motionbase.pc" "$cmake/motionbaseConfig.cmake" \
    "$cmake/motionbaseConfigVersion.cmake"; do
    if [ -d "$file" ]; then refuse "$file is a folder, where a file is to go: remove it or choose another PREFIX"; fi
done
for header in "$@"; do
    if [ -d "$include/${header##*/}" ]; then refuse "$include/${header##*/} is a folder, where a header is to go"; fi
done
install -d "$lib/pkgconfig" "$cmake" "$include"
install -m 644 "$archive" "$lib/libmb.a"
install -m 644 "$@" "$include/"
sed -e "s|@VERSION@|$version|" "$here/motionbase.pc.in" >"$lib/pkgconfig/motionbase.pc"
for name in motionbaseConfig motionbaseConfigVersion; do
    sed -e "s|@VERSION@|$version|" "$here/$name.cmake.in" >"$cmake/$name.cmake"
done
echo "installed libmb $version ($target) in $prefix"
