#include <cellrad/export/atomic_file.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <fstream>
#include <ostream>
#include <streambuf>
#include <string>
#include <vector>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace cellrad::exporting {
namespace {

Error io_error(const std::string& what, const fs::path& p, int err) {
  return Error{ErrorKind::Io, what + ": " + std::strerror(err), p.string(), 0};
}

bool pid_is_dead(const std::string& text);

/// Removes NAME.tmp.PID beside `path` whose PID is not a running process (a killed run's).
void remove_stale_temporaries(const fs::path& path) {
  std::error_code ec;
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  const std::string prefix = path.filename().string() + ".tmp.";
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
    if (pid_is_dead(name.substr(prefix.size()))) {
      std::error_code rm;
      fs::remove(it->path(), rm);
    }
  }
}

thread_local OutputGroup* t_group = nullptr;

constexpr std::string_view kJournalPrefix = ".cellrad-commit.";

bool pid_is_dead(const std::string& text) {
  if (text.empty() || text.size() > 9 || text.find_first_not_of("0123456789") != std::string::npos) return false;
  const pid_t pid = static_cast<pid_t>(std::stol(text));
  return pid != ::getpid() && ::kill(pid, 0) != 0 && errno == ESRCH;
}

Status fsync_path(const fs::path& p, int flags) {
  const int fd = ::open(p.c_str(), flags | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;  // before any allocation below can change it
    return io_error("cannot open to sync", p, err);
  }
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  // A folder on a file system that cannot sync directories (EINVAL) is not a write failure; a file is.
  if (rc != 0 && !((flags & O_DIRECTORY) && err == EINVAL)) return io_error("cannot sync", p, err);
  return {};
}

const char* kind_of(const fs::file_status& st) {
  switch (st.type()) {
    case fs::file_type::directory: return "a directory";
    case fs::file_type::symlink: return "a symbolic link";
    case fs::file_type::block: case fs::file_type::character: return "a device";
    case fs::file_type::fifo: return "a FIFO";
    case fs::file_type::socket: return "a socket";
    default: return nullptr;
  }
}

}  // namespace

Status check_output_targets(std::span<const OutputTarget> outputs, std::span<const std::string> inputs) {
  for (std::size_t k = 0; k < outputs.size(); ++k) {
    const auto& o = outputs[k];
    std::error_code ec;
    const auto st = fs::symlink_status(o.path, ec);
    if (!ec && fs::exists(st)) {
      if (const char* kind = kind_of(st))
        return bad_input(o.path.string(), 0, o.option + " names " + std::string(kind) + "; cellrad only replaces regular files");
      for (const auto& in : inputs) {
        std::error_code e2;
        if (fs::equivalent(o.path, in, e2))
          return bad_input(o.path.string(), 0, o.option + " names an input of this run (" + in + "); choose another output path");
      }
    }
    for (std::size_t j = 0; j < k; ++j) {
      // Each lookup its own error code: a path that cannot be resolved is not "the same".
      std::error_code ea, eb, ee;
      const auto ca = fs::weakly_canonical(o.path, ea), cb = fs::weakly_canonical(outputs[j].path, eb);
      const bool same = (!ea && !eb && ca == cb) || fs::equivalent(o.path, outputs[j].path, ee);
      if (same) return bad_input(o.path.string(), 0, o.option + " and " + outputs[j].option + " name the same file");
    }
    const fs::path dir = o.path.has_parent_path() ? o.path.parent_path() : fs::path(".");
    std::error_code e3;
    if (fs::is_directory(dir, e3) && ::access(dir.c_str(), W_OK) != 0) {
      const int err = errno;
      return bad_input(o.path.string(), 0, o.option + ": cannot write in " + dir.string() + ": " + std::strerror(err));
    }
    if (fs::exists(dir, e3) && !fs::is_directory(dir, e3))
      return bad_input(o.path.string(), 0, o.option + ": " + dir.string() + " is not a directory");
  }
  return {};
}

Status write_atomically(const fs::path& path, const std::function<Status(const fs::path&)>& write) {
  std::error_code ec;
  if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
  if (ec) return Error{ErrorKind::Io, "cannot create directory: " + ec.message(), path.string(), 0};
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  recover_interrupted_commits(dir);  // before the stale temporaries go: a journal may name them
  remove_stale_temporaries(path);
  auto tmp = path;
  tmp += ".tmp." + std::to_string(::getpid());
  Status st = write(tmp);
  if (st) {
    const auto size = fs::file_size(tmp, ec);
    if (ec) st = Error{ErrorKind::Io, "writer produced no file", path.string(), 0};
    else if (size == 0) st = Error{ErrorKind::Io, "writer produced an empty file", path.string(), 0};
  }
  if (st) st = fsync_path(tmp, O_RDONLY);
  if (!st) {
    fs::remove(tmp, ec);
    return st;
  }
  if (t_group) {
    t_group->add({tmp, path});
    return {};
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    fs::remove(tmp, ec);
    return io_error("cannot replace the file", path, err);
  }
  return fsync_path(path.has_parent_path() ? path.parent_path() : fs::path("."), O_RDONLY | O_DIRECTORY);
}

namespace {

/// The temporary holds what was meant: its size, and its first kVerifyBytes read back. Unit:
/// bytes. Reason: the header is what a reader checks first (VTK's XML declaration, NumPy's magic
/// and shape, the CSV's column names); a file system that lost or garbled the start of a write
/// without an error is caught before the rename, at the cost of one small read.
constexpr std::size_t kVerifyBytes = 4096;

/// Writes all n bytes at p to fd, retrying on EINTR and short writes. Returns 0, or the errno of
/// the failure (EIO when write(2) returned 0, which it should not for a regular file).
int write_all(int fd, const char* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return w < 0 ? errno : EIO;
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return 0;
}

Status verify_written(const fs::path& tmp, const fs::path& path, std::uintmax_t total, std::string_view head_bytes) {
  std::error_code ec;
  const auto size = fs::file_size(tmp, ec);
  if (ec || size != total)
    return Error{ErrorKind::Io, "the written file has " + std::to_string(ec ? 0 : size) + " bytes, not " + std::to_string(total),
                 path.string(), 0};
  const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    return io_error("cannot read back the written file", path, err);
  }
  char head[kVerifyBytes];
  const std::size_t want = std::min(head_bytes.size(), kVerifyBytes);
  std::size_t got = 0;
  while (got < want) {
    const ssize_t n = ::read(fd, head + got, want - got);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    got += static_cast<std::size_t>(n);
  }
  ::close(fd);
  if (got != want || std::memcmp(head, head_bytes.data(), want) != 0)
    return Error{ErrorKind::Io, "the written file does not read back as written (its first " + std::to_string(want) + " bytes)",
                 path.string(), 0};
  return {};
}

}  // namespace

Status write_bytes_atomically(const fs::path& path, std::string_view bytes) {
  return write_atomically(path, [&](const fs::path& tmp) -> Status {
    // Messages name the target: the temporary is removed, `path` is what the user asked for.
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) {
      const int err = errno;
      return io_error("cannot create a temporary file beside it", path, err);
    }
    if (const int err = write_all(fd, bytes.data(), bytes.size()); err != 0) {
      ::close(fd);
      return io_error("cannot write", path, err);
    }
    if (::close(fd) != 0) {
      const int err = errno;
      return io_error("cannot write", path, err);
    }
    return verify_written(tmp, path, bytes.size(), bytes);
  });
}

namespace {

/// The stream buffer of write_stream_atomically. Unit: bytes. Reason: large enough that write(2)
/// calls are few (a 10^6-patch .vtp is ~140 MB: 140 calls), small beside any output worth
/// streaming.
constexpr std::size_t kStreamBufferBytes = std::size_t{1} << 20;

/// An output stream buffer on a file descriptor. Every write(2) is checked; the first failure's
/// errno is kept and everything after it is discarded, so the stream itself never fails (VTK's
/// writer, on a failed stream, tries to delete a file by a name it does not have). Seeks flush and
/// move the descriptor; positions count every byte accepted, written or discarded. The first
/// kVerifyBytes bytes are kept for the read-back check.
class FdStreamBuf final : public std::streambuf {
 public:
  explicit FdStreamBuf(int fd) : fd_(fd), buf_(kStreamBufferBytes) { setp(buf_.data(), buf_.data() + buf_.size()); }
  int error() const { return err_; }
  std::uintmax_t end() const { return end_; }
  const std::string& head() const { return head_; }
  void flush_buffer() {
    const char* p = pbase();
    std::size_t left = static_cast<std::size_t>(pptr() - pbase());
    record_head(p, left);
    pos_ += left;
    end_ = std::max(end_, pos_);
    if (err_ == 0) err_ = write_all(fd_, p, left);
    setp(buf_.data(), buf_.data() + buf_.size());
  }

 protected:
  int_type overflow(int_type ch) override {
    flush_buffer();
    if (!traits_type::eq_int_type(ch, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(ch);
      pbump(1);
    }
    return traits_type::not_eof(ch);
  }
  int sync() override {
    flush_buffer();
    return 0;
  }
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override {
    const auto here = static_cast<off_type>(pos_) + (pptr() - pbase());
    if (off == 0 && dir == std::ios_base::cur) return pos_type(here);  // tellp
    if (!(which & std::ios_base::out)) return pos_type(off_type(-1));
    const off_type base = dir == std::ios_base::beg ? 0 : dir == std::ios_base::cur ? here : static_cast<off_type>(std::max(end_, pos_ + static_cast<std::uintmax_t>(pptr() - pbase())));
    return seekpos(pos_type(base + off), which);
  }
  pos_type seekpos(pos_type target, std::ios_base::openmode which) override {
    if (!(which & std::ios_base::out) || static_cast<off_type>(target) < 0) return pos_type(off_type(-1));
    flush_buffer();
    pos_ = static_cast<std::uintmax_t>(static_cast<off_type>(target));
    if (err_ == 0 && ::lseek(fd_, static_cast<off_t>(pos_), SEEK_SET) < 0) err_ = errno;
    return target;
  }

 private:
  void record_head(const char* p, std::size_t n) {
    if (pos_ >= kVerifyBytes) return;
    const std::size_t at = static_cast<std::size_t>(pos_);
    const std::size_t take = std::min(n, kVerifyBytes - at);
    if (head_.size() < at + take) head_.resize(at + take);
    std::memcpy(head_.data() + at, p, take);
  }
  int fd_;
  std::vector<char> buf_;
  std::uintmax_t pos_ = 0;  // the file position of pbase()
  std::uintmax_t end_ = 0;  // the file's size so far
  std::string head_;
  int err_ = 0;
};

}  // namespace

Status write_stream_atomically(const fs::path& path, const std::function<Status(std::ostream&)>& write) {
  return write_atomically(path, [&](const fs::path& tmp) -> Status {
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) {
      const int err = errno;
      return io_error("cannot create a temporary file beside it", path, err);
    }
    // Everything that can throw (the 1 MiB buffer's allocation, VTK inside `write`) is inside the
    // try: no descriptor or temporary is left behind by an exception.
    Status st;
    int werr = 0;
    std::uintmax_t written = 0;
    std::string head;
    try {
      FdStreamBuf buf(fd);
      std::ostream out(&buf);
      st = write(out);
      out.flush();
      buf.flush_buffer();
      werr = buf.error();
      written = buf.end();
      head = buf.head();
    } catch (...) {
      ::close(fd);
      std::error_code ec;
      fs::remove(tmp, ec);
      throw;
    }
    if (::close(fd) != 0 && st && werr == 0) {
      const int err = errno;
      return io_error("cannot write", path, err);
    }
    if (werr != 0) return io_error("cannot write", path, werr);
    if (!st) return st;
    return verify_written(tmp, path, written, head);
  });
}

Status write_text_atomically(const fs::path& path, const std::string& text) { return write_bytes_atomically(path, text); }

namespace {

fs::path dir_of(const fs::path& p) { return p.has_parent_path() ? p.parent_path() : fs::path("."); }

/// The journal: one "tmp\ttarget\n" line per staged file, absolute paths, written with write(2)
/// to a temporary, fsynced and renamed (a journal is complete or absent).
Status write_journal(const fs::path& journal, const std::vector<OutputGroup::Staged>& staged) {
  std::string text;
  for (const auto& s : staged) text += fs::absolute(s.tmp).string() + "\t" + fs::absolute(s.target).string() + "\n";
  auto tmp = journal;
  tmp += ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    return io_error("cannot create the commit journal", journal, err);
  }
  if (const int err = write_all(fd, text.data(), text.size()); err != 0) {
    ::close(fd);
    ::unlink(tmp.c_str());
    return io_error("cannot write the commit journal", journal, err);
  }
  const int rc = ::fsync(fd), err = errno;
  ::close(fd);
  if (rc != 0 || ::rename(tmp.c_str(), journal.c_str()) != 0) {
    const int e = rc != 0 ? err : errno;
    ::unlink(tmp.c_str());
    return io_error("cannot write the commit journal", journal, e);
  }
  return fsync_path(dir_of(journal), O_RDONLY | O_DIRECTORY);
}

/// Renames every staged file whose temporary still exists (a re-run after a partial commit
/// finds the done ones gone), then syncs the folders.
Status apply_journal(const std::vector<OutputGroup::Staged>& staged) {
  Status result;
  for (const auto& s : staged) {
    std::error_code ec;
    if (!fs::exists(s.tmp, ec)) continue;
    if (::rename(s.tmp.c_str(), s.target.c_str()) != 0 && result) {
      const int err = errno;
      result = io_error("cannot replace the file", s.target, err);
    }
  }
  for (const auto& s : staged)
    if (auto st = fsync_path(dir_of(s.target), O_RDONLY | O_DIRECTORY); !st && result) result = st;
  return result;
}

}  // namespace

OutputGroup::OutputGroup() : outer_(t_group) { t_group = this; }

OutputGroup::~OutputGroup() {
  t_group = outer_;
  if (committed_) return;
  for (const auto& s : staged_) {
    std::error_code ec;
    fs::remove(s.tmp, ec);
  }
}

void OutputGroup::add(Staged s) { staged_.push_back(std::move(s)); }

Status OutputGroup::commit() {
  t_group = outer_;  // from here on, writes rename at once again
  if (staged_.empty()) return {};
  const fs::path journal = dir_of(staged_.front().target) / (std::string(kJournalPrefix) + std::to_string(::getpid()));
  if (auto st = write_journal(journal, staged_); !st) return st;  // nothing renamed; ~ removes the temporaries
  committed_ = true;  // the journal names the temporaries now: they must survive a failure below
  if (auto st = apply_journal(staged_); !st) return st;
  ::unlink(journal.c_str());
  return fsync_path(dir_of(journal), O_RDONLY | O_DIRECTORY);
}

std::size_t recover_interrupted_commits(const fs::path& dir) {
  std::size_t completed = 0;
  std::error_code ec;
  std::vector<fs::path> journals;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.compare(0, kJournalPrefix.size(), kJournalPrefix) != 0) continue;
    std::string rest = name.substr(kJournalPrefix.size());
    const bool is_tmp = rest.size() > 4 && rest.compare(rest.size() - 4, 4, ".tmp") == 0;
    if (is_tmp) rest.resize(rest.size() - 4);
    if (!pid_is_dead(rest)) continue;
    if (is_tmp) {  // a journal never completed: its commit never started
      std::error_code rm;
      fs::remove(it->path(), rm);
    } else {
      journals.push_back(it->path());
    }
  }
  for (const auto& j : journals) {
    std::ifstream in(j);
    std::vector<OutputGroup::Staged> staged;
    std::string line;
    while (std::getline(in, line)) {
      const auto tab = line.find('\t');
      if (tab == std::string::npos) continue;
      staged.push_back({line.substr(0, tab), line.substr(tab + 1)});
    }
    if (in.bad()) continue;
    if (apply_journal(staged)) {
      ::unlink(j.c_str());
      ++completed;
    }
  }
  return completed;
}

}  // namespace cellrad::exporting
