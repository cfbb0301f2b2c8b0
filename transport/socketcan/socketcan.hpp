// feedrig SocketCAN port (Linux, C++17): a raw CAN socket that moves
// co_frame_t (transport/can/co_link.h) in batches (recvmmsg/sendmmsg),
// with CAN FD enabled, kernel id filters, and controller error frames turned
// into bus events. Shared by feedrig-fw --link can and feedrig-plant --link can.
#pragma once

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "co_link.h"

namespace feedrig::canport {

inline uint64_t mono_us() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000u + static_cast<uint64_t>(ts.tv_nsec) / 1000u;
}

struct CanError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// What a received error frame says.
enum class BusEvent { none, error_passive, error_active, bus_off, restarted };

class CanSocket {
 public:
  static constexpr int kBatch = 32;

  // Opens `ifname` with CAN FD and the given receive filters (id, mask pairs). need_fd: the
  // interface must carry CAN FD (MTU 72); false (classic mode): MTU 16 or 72 (FD frames are then
  // still received, to be refused as malformed).
  CanSocket(const std::string& ifname, const std::vector<can_filter>& filters, bool error_frames,
            bool need_fd = true)
      : ifname_(ifname) {
    fd_ = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd_ < 0) {
      throw CanError("can: socket(PF_CAN): " + std::string(std::strerror(errno)) +
                     " (this kernel has no SocketCAN: run inside scripts/can-vm.sh, see docs/can-vm.md)");
    }
    ifreq ifr{};
    if (ifname.size() >= IFNAMSIZ) throw CanError("can: interface name too long: " + ifname);
    std::strncpy(ifr.ifr_name, ifname.c_str(), IFNAMSIZ - 1);
    if (ioctl(fd_, SIOCGIFINDEX, &ifr) < 0) {
      const std::string e = std::strerror(errno);
      close(fd_);
      throw CanError("can: no interface " + ifname + " (" + e + "); create it with: ip link add dev " +
                     ifname + " type vcan && ip link set " + ifname + " mtu 72 up");
    }
    const int index = ifr.ifr_ifindex;
    if (ioctl(fd_, SIOCGIFMTU, &ifr) == 0 && ifr.ifr_mtu != CANFD_MTU &&
        (need_fd || ifr.ifr_mtu != static_cast<int>(CAN_MTU))) {
      close(fd_);
      throw CanError("can: " + ifname + " has MTU " + std::to_string(ifr.ifr_mtu) +
                     (need_fd ? ": the plant link needs CAN FD (ip link set " + ifname +
                                    " mtu 72, or --can-mode classic on a classic bus)"
                              : ": classic mode needs a CAN interface (MTU 16 or 72)"));
    }
    int on = 1;
    setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on);
    if (!filters.empty()) {
      setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                 static_cast<socklen_t>(filters.size() * sizeof(can_filter)));
    }
    if (error_frames) {
      can_err_mask_t m = CAN_ERR_BUSOFF | CAN_ERR_CRTL | CAN_ERR_RESTARTED;
      setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &m, sizeof m);
    }
    int buf = 1 << 20;
    setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &buf, sizeof buf);
    setsockopt(fd_, SOL_SOCKET, SO_SNDBUF, &buf, sizeof buf);
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = index;
    if (bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
      const std::string e = std::strerror(errno);
      close(fd_);
      throw CanError("can: bind to " + ifname + ": " + e);
    }
    for (int i = 0; i < kBatch; ++i) {
      iov_[i].iov_base = &rx_[i];
      iov_[i].iov_len = sizeof rx_[i];
      msgs_[i] = mmsghdr{};
      msgs_[i].msg_hdr.msg_iov = &iov_[i];
      msgs_[i].msg_hdr.msg_iovlen = 1;
    }
  }
  ~CanSocket() {
    if (fd_ >= 0) close(fd_);
  }
  CanSocket(const CanSocket&) = delete;
  CanSocket& operator=(const CanSocket&) = delete;

  int fd() const { return fd_; }
  const std::string& ifname() const { return ifname_; }

  // Waits up to timeout_us (< 0: forever) for something to read. 1 ready, 0 timeout, -1 signal.
  int wait(int64_t timeout_us) {
    pollfd p{fd_, POLLIN, 0};
    timespec ts{};
    timespec* tp = nullptr;
    if (timeout_us >= 0) {
      ts.tv_sec = static_cast<time_t>(timeout_us / 1000000);
      ts.tv_nsec = static_cast<long>((timeout_us % 1000000) * 1000);
      tp = &ts;
    }
    const int rc = ppoll(&p, 1, tp, nullptr);
    if (rc < 0) return -1;
    return rc > 0 ? 1 : 0;
  }

  // Reads what is there without blocking; calls on_frame(co_frame_t) and on_event(BusEvent).
  template <class F, class E>
  int receive(F&& on_frame, E&& on_event) {
    const int n = recvmmsg(fd_, msgs_, kBatch, MSG_DONTWAIT, nullptr);
    if (n <= 0) return 0;
    for (int i = 0; i < n; ++i) {
      const canfd_frame& c = rx_[i];
      const size_t bytes = msgs_[i].msg_len;
      if (c.can_id & CAN_ERR_FLAG) {
        on_event(error_event(c));
        continue;
      }
      if (c.can_id & (CAN_RTR_FLAG | CAN_EFF_FLAG)) {
        co_frame_t f{};
        f.id = 0xFFFFFFFFu;  // not ours: handed on as malformed
        on_frame(f);
        continue;
      }
      co_frame_t f{};
      f.id = c.can_id & CAN_SFF_MASK;
      f.fd = bytes == CANFD_MTU ? 1 : 0;
      f.len = c.len > CO_MAX_DATA ? static_cast<uint8_t>(CO_MAX_DATA) : c.len;
      std::memcpy(f.data, c.data, f.len);
      on_frame(f);
    }
    return n;
  }

  // Queues a frame for send_queued().
  void queue(const co_frame_t& f) {
    if (nq_ == kBatch) send_queued();
    canfd_frame& c = tx_[nq_];
    std::memset(&c, 0, sizeof c);
    c.can_id = f.id & CAN_SFF_MASK;
    c.len = f.len;
    std::memcpy(c.data, f.data, f.len);
    txiov_[nq_].iov_base = &c;
    txiov_[nq_].iov_len = f.fd ? CANFD_MTU : CAN_MTU;
    txmsgs_[nq_] = mmsghdr{};
    txmsgs_[nq_].msg_hdr.msg_iov = &txiov_[nq_];
    txmsgs_[nq_].msg_hdr.msg_iovlen = 1;
    ++nq_;
  }
  // Sends the queued frames in one call; returns 0, or the errno of the first failure
  // (ENETDOWN: interface down, ENOBUFS: queue full), the rest of the batch dropped.
  int send_queued() {
    int off = 0;
    int err = 0;
    while (off < nq_) {
      const int n = sendmmsg(fd_, txmsgs_ + off, static_cast<unsigned>(nq_ - off), 0);
      if (n < 0) {
        if (errno == EINTR) continue;
        err = errno;
        break;
      }
      off += n;
    }
    nq_ = 0;
    return err;
  }
  int send(const co_frame_t& f) {
    queue(f);
    return send_queued();
  }

  static BusEvent error_event(const canfd_frame& c) {
    if (c.can_id & CAN_ERR_BUSOFF) return BusEvent::bus_off;
    if (c.can_id & CAN_ERR_RESTARTED) return BusEvent::restarted;
    if (c.can_id & CAN_ERR_CRTL) {
      const uint8_t d1 = c.data[1];
      if (d1 & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) return BusEvent::error_passive;
#ifdef CAN_ERR_CRTL_ACTIVE
      if (d1 & CAN_ERR_CRTL_ACTIVE) return BusEvent::error_active;
#endif
    }
    return BusEvent::none;
  }

 private:
  std::string ifname_;
  int fd_ = -1;
  canfd_frame rx_[kBatch];
  iovec iov_[kBatch];
  mmsghdr msgs_[kBatch];
  canfd_frame tx_[kBatch];
  iovec txiov_[kBatch];
  mmsghdr txmsgs_[kBatch];
  int nq_ = 0;
};

inline can_filter exact(uint32_t id) { return can_filter{id, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG}; }

}  // namespace feedrig::canport
