// The one rule for names that become paths (docs/security.md). Datasets come from the internet:
// a scene token, log name, split name, camera file or agent name read from a file or the command
// line and joined into a path must be a *plain name* — one path component that cannot leave the
// folder it is joined to — or it is refused with one line naming the file, the field and the
// value. Paths a dataset may spell with several components (NAVSIM's `data_path`, nuScenes'
// `sample_data.filename`) are resolved and checked to stay under their root, symlinks included.
// Torch-free.
#pragma once
#include <string>
#include <string_view>

namespace prix {

// Longest plain name in bytes (NAME_MAX on Linux).
constexpr size_t kMaxPlainNameBytes = 255;

// Why `name` is not a plain name, or "" when it is. A plain name is non-empty, at most 255 bytes,
// holds no '/', '\\', NUL or other control character (bytes < 0x20 and 0x7f), does not start with
// '.' (so neither "." nor ".." nor hidden files) and is not itself a '..' component.
std::string plain_name_problem(std::string_view name);
inline bool is_plain_name(std::string_view name) { return plain_name_problem(name).empty(); }

// `s` for an error message: quoted with '...', non-printable bytes (and '\'' and '\\') escaped as
// \xNN / \' / \\, cut after 120 bytes with the total length said. Never a raw control byte.
std::string quote_for_message(std::string_view s);

// Throws prix::FileError(file, "<field> '<value>' is not a plain name (<why>)") unless plain.
// `file` is where the name was read (a file, "--split", a dataset folder); returns `name`.
const std::string& check_plain_name(const std::string& name, const std::string& file, const std::string& field);

// `root`/`name` after check_plain_name, also checked to resolve under `root` (weakly_canonical:
// an existing symlink named `name` that leads elsewhere is refused). Returns root + "/" + name.
std::string join_under(const std::string& root, const std::string& name, const std::string& file,
                       const std::string& field);

// A relative path of one or more components (`log/CAM_F0/x.jpg`) under `root`: refused when it is
// absolute, empty, holds a NUL / control byte, '\\', a '.' or '..' component, or when it resolves
// (weakly_canonical, symlinks included) outside weakly_canonical(root). Returns root + "/" + rel.
std::string resolve_under(const std::string& root, const std::string& rel, const std::string& file,
                          const std::string& field);

// True when `path` (existing or not) resolves, symlinks included, to `root` or below it.
bool path_is_under(const std::string& root, const std::string& path);

}  // namespace prix
