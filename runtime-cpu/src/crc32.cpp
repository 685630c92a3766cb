// Forwarding file: fuzz/run_fuzz.sh still compiles this path. The source is spec/src/crc32.cpp (the
// format library); remove this file once the fuzz script names that path.
#include "../../spec/src/crc32.cpp"
