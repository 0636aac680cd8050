#pragma once
/// @file What build of hrsg this is: `hrsg --version` prints it and every
/// manifest.json records it ("build": "version", "commit").

namespace hrsg::supervisor {

/// The project version of the top-level CMakeLists.txt, e.g. "0.1.0".
const char* Version();
/// The source tree's commit when it was built (`git describe --always
/// --dirty --abbrev=12`: a 12-digit hash, "-dirty" if the tree had
/// uncommitted changes), or "unknown" if it was not built from a git checkout.
const char* SourceCommit();

}  // namespace hrsg::supervisor
