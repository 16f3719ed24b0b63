// Test support for the LLM designer's tests: a local Chat Completions server that answers
// with scripted responses (POSIX sockets on 127.0.0.1, an ephemeral port, one thread per
// connection), builders for replies in the wire format of the real services, and a check
// that every tool call of a request is followed by its result.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace appl::agent::llm_testing {
using nlohmann::json;

// ---------------------------------------------------------------- the scripted server

struct Scripted {
  Scripted(int status, std::string body, double delay_s = 0, std::vector<std::string> headers = {})
      : status(status), body(std::move(body)), delay_s(delay_s), headers(std::move(headers)) {}
  int status;
  std::string body;
  double delay_s;                     // wait this long before answering
  std::vector<std::string> headers;   // extra response headers
};

struct Received {
  std::string method, path;
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;
  json Json() const { return json::parse(body); }
};

class ScriptServer {
 public:
  explicit ScriptServer(std::vector<Scripted> script) : script_(script.begin(), script.end()) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    EXPECT_GE(fd_, 0);
    int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = 0;  // ephemeral
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    EXPECT_EQ(::listen(fd_, 16), 0);
    socklen_t len = sizeof addr;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len);
    port_ = ntohs(addr.sin_port);
    loop_ = std::thread([this] { Loop(); });
  }
  ~ScriptServer() {
    stop_ = true;
    loop_.join();
    for (auto& w : workers_) w.join();
    ::close(fd_);
  }

  std::string base_url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/v1"; }
  std::vector<Received> received() {
    std::lock_guard<std::mutex> lock(mu_);
    return received_;
  }
  size_t left() {
    std::lock_guard<std::mutex> lock(mu_);
    return script_.size();
  }

 private:
  void Loop() {
    while (!stop_) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      const int c = ::accept(fd_, nullptr, nullptr);
      if (c < 0) continue;
      workers_.emplace_back([this, c] { Serve(c); });
    }
  }

  void Serve(int c) {
    timeval tv{2, 0};
    ::setsockopt(c, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    std::string data;
    char buf[65536];
    size_t header_end = std::string::npos;
    size_t content_length = 0;
    Received r;
    while (true) {
      const ssize_t n = ::recv(c, buf, sizeof buf, 0);
      if (n <= 0) {
        ::close(c);
        return;
      }
      data.append(buf, static_cast<size_t>(n));
      if (header_end == std::string::npos && (header_end = data.find("\r\n\r\n")) != std::string::npos) {
        std::istringstream head(data.substr(0, header_end));
        std::string line;
        std::getline(head, line);
        std::istringstream first(line);
        first >> r.method >> r.path;
        while (std::getline(head, line)) {
          if (!line.empty() && line.back() == '\r') line.pop_back();
          const size_t colon = line.find(':');
          if (colon == std::string::npos) continue;
          std::string name = line.substr(0, colon), value = line.substr(colon + 1);
          for (auto& ch : name) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
          while (!value.empty() && value.front() == ' ') value.erase(value.begin());
          r.headers[name] = value;
        }
        if (r.headers.count("content-length")) content_length = std::stoul(r.headers["content-length"]);
      }
      if (header_end != std::string::npos && data.size() >= header_end + 4 + content_length) break;
    }
    r.body = data.substr(header_end + 4, content_length);
    Scripted reply{500, R"({"error": {"message": "the test script is exhausted"}})"};
    {
      std::lock_guard<std::mutex> lock(mu_);
      received_.push_back(r);
      if (!script_.empty()) {
        reply = script_.front();
        script_.pop_front();
      }
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(reply.delay_s);
    while (!stop_ && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::string out = "HTTP/1.1 " + std::to_string(reply.status) + (reply.status == 200 ? " OK" : " Error") +
                      "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(reply.body.size()) +
                      "\r\nConnection: close\r\n";
    for (const auto& h : reply.headers) out += h + "\r\n";
    out += "\r\n" + reply.body;
    ::send(c, out.data(), out.size(), MSG_NOSIGNAL);
    ::shutdown(c, SHUT_RDWR);
    ::close(c);
  }

  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread loop_;
  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::deque<Scripted> script_;
  std::vector<Received> received_;
};

// ------------------------------------------------------- Chat Completions wire format

inline json Completion(json message, const std::string& finish = "tool_calls", int prompt_tokens = 1000,
                int completion_tokens = 50) {
  return {{"id", "chatcmpl-test"},
          {"object", "chat.completion"},
          {"created", 1765000000},
          {"model", "test-model"},
          {"choices", {{{"index", 0}, {"message", std::move(message)}, {"finish_reason", finish}}}},
          {"usage",
           {{"prompt_tokens", prompt_tokens},
            {"completion_tokens", completion_tokens},
            {"total_tokens", prompt_tokens + completion_tokens}}}};
}

// A tool call; arguments sent as a JSON string (the standard) unless `as_object`.
inline json Call(const std::string& id, const std::string& name, const json& args, bool as_object = false) {
  json c = {{"type", "function"}, {"function", {{"name", name}, {"arguments", as_object ? args : json(args.dump())}}}};
  if (!id.empty()) c["id"] = id;
  return c;
}

inline Scripted Reply(std::vector<json> calls, const std::string& finish = "tool_calls") {
  return {200, Completion({{"role", "assistant"}, {"content", nullptr}, {"tool_calls", calls}}, finish).dump()};
}

inline Scripted Text(const std::string& content, const std::string& finish = "stop") {
  return {200, Completion({{"role", "assistant"}, {"content", content}}, finish).dump()};
}

// Every assistant message with tool calls is followed by exactly its tool messages.
inline void ExpectPaired(const json& messages) {
  for (size_t i = 0; i < messages.size(); ++i) {
    const json& m = messages[i];
    if (m.at("role") == "tool") {
      ADD_FAILURE() << "a tool message without its assistant message at " << i;
    }
    if (m.at("role") != "assistant" || !m.contains("tool_calls")) continue;
    const json& calls = m.at("tool_calls");
    for (size_t k = 0; k < calls.size(); ++k) {
      ASSERT_LT(i + 1 + k, messages.size()) << "tool results missing after message " << i;
      const json& t = messages[i + 1 + k];
      EXPECT_EQ(t.at("role"), "tool");
      EXPECT_EQ(t.at("tool_call_id"), calls[k].at("id"));
      EXPECT_TRUE(calls[k].at("function").at("arguments").is_string()) << "arguments go back as a JSON string";
    }
    i += calls.size();
  }
}

}  // namespace appl::agent::llm_testing
