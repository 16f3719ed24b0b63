// The Chat Completions client of the LLM backend: libcurl transport, bounded retries
// with seeded backoff jitter, the request budget, and the JSONL transcript that records
// every exchange (live) or answers every request from a recording (replay).
#include <curl/curl.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <mutex>
#include <thread>

#include "appl/agent/llm.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"

namespace appl::agent {
namespace fs = std::filesystem;
using nlohmann::json;

void LlmOptions::Validate() const {
  APPL_CHECK(!base_url.empty(), "llm base_url: must not be empty");
  APPL_CHECK(base_url.rfind("http://", 0) == 0 || base_url.rfind("https://", 0) == 0, "llm base_url '", base_url,
             "': expected an http:// or https:// URL");
  APPL_CHECK(std::isfinite(temperature) && temperature >= 0 && temperature <= 2, "llm temperature ", temperature,
             ": expected a number in [0, 2]");
  APPL_CHECK(max_tokens >= 1, "llm max_tokens ", max_tokens, ": expected an integer >= 1");
  APPL_CHECK(connect_timeout_s > 0 && request_timeout_s > 0, "llm timeouts (connect ", connect_timeout_s,
             " s, request ", request_timeout_s, " s): expected positive seconds");
  APPL_CHECK(max_retries >= 0 && max_retries <= 20, "llm max_retries ", max_retries, ": expected an integer in [0, 20]");
  APPL_CHECK(backoff_initial_s >= 0 && backoff_max_s >= backoff_initial_s, "llm backoff (initial ", backoff_initial_s,
             " s, max ", backoff_max_s, " s): expected 0 <= initial <= max");
  APPL_CHECK(max_requests >= 1, "llm max_requests ", max_requests, ": expected an integer >= 1");
  APPL_CHECK(context_turns >= 1, "llm context_turns ", context_turns, ": expected an integer >= 1");
  APPL_CHECK(max_tool_result_chars >= 200, "llm max_tool_result_chars ", max_tool_result_chars,
             ": expected at least 200");
  APPL_CHECK(max_repeated_failures >= 2, "llm max_repeated_failures ", max_repeated_failures,
             ": expected an integer >= 2");
  APPL_CHECK(std::isfinite(usd_per_mtok_input) && std::isfinite(usd_per_mtok_output) && usd_per_mtok_input >= 0 &&
                 usd_per_mtok_output >= 0,
             "llm prices (", usd_per_mtok_input, ", ", usd_per_mtok_output,
             " USD per million tokens): expected numbers >= 0");
  APPL_CHECK(max_idle_replies >= 1, "llm max_idle_replies ", max_idle_replies, ": expected an integer >= 1");
}

namespace {

std::string Trim(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  size_t b = 0;
  while (b < s.size() && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  return s.substr(b);
}

// Replaces every occurrence of the key (a secret) in `text`.
std::string Redact(std::string text, const std::string& key) {
  if (key.empty()) return text;
  size_t pos = 0;
  while ((pos = text.find(key, pos)) != std::string::npos) {
    text.replace(pos, key.size(), "[redacted]");
    pos += 10;
  }
  return text;
}

std::string Snippet(const std::string& s, size_t n = 300) { return s.size() <= n ? s : s.substr(0, n) + "..."; }

void CurlGlobalInit() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

size_t WriteBody(char* data, size_t size, size_t n, void* user) {
  static_cast<std::string*>(user)->append(data, size * n);
  return size * n;
}

size_t ReadHeader(char* data, size_t size, size_t n, void* user) {
  std::string line(data, size * n);
  auto* attempt = static_cast<HttpAttempt*>(user);
  std::string lower = line;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  if (lower.rfind("retry-after:", 0) == 0) {
    const std::string v = Trim(line.substr(12));
    char* end = nullptr;
    const double s = std::strtod(v.c_str(), &end);
    if (end != v.c_str() && std::isfinite(s) && s >= 0) attempt->retry_after_s = s;
  }
  return size * n;
}

bool Retryable(const HttpAttempt& a) {
  if (a.timed_out || a.status == 0) return true;  // no response: timeout, refused, reset
  return a.status == 408 || a.status == 429 || (a.status >= 500 && a.status <= 599);
}

std::string Describe(const HttpAttempt& a) {
  if (a.timed_out) return "timed out after " + std::to_string(a.wall_s) + " s";
  if (a.status == 0) return "no response (" + a.transport_error + ")";
  return "HTTP " + std::to_string(a.status) + ": " + Snippet(a.body);
}

}  // namespace

std::string ReadApiKey(const fs::path& key_file) {
  if (!key_file.empty()) {
    std::error_code ec;
    APPL_CHECK(fs::is_regular_file(key_file, ec), "--llm-key-file '", key_file.string(),
               "': does not exist or is not a file");
    const std::string key = Trim(ReadFile(key_file));
    APPL_CHECK(!key.empty(), "--llm-key-file '", key_file.string(), "': is empty");
    APPL_CHECK(key.find('\n') == std::string::npos && key.find('\r') == std::string::npos, "--llm-key-file '",
               key_file.string(), "': expected one line holding the key");
    return key;
  }
  for (const char* var : {"APPL_LLM_API_KEY", "OPENAI_API_KEY"}) {
    const char* v = std::getenv(var);
    if (v != nullptr && !Trim(v).empty()) return Trim(v);
  }
  return "";
}

HttpAttempt HttpPostJson(const std::string& url, const std::string& api_key, const std::string& body,
                         double connect_timeout_s, double request_timeout_s) {
  CurlGlobalInit();
  HttpAttempt attempt;
  CURL* curl = curl_easy_init();
  if (curl == nullptr) {
    attempt.transport_error = "curl_easy_init failed";
    return attempt;
  }
  struct curl_slist* headers = nullptr;
  headers = curl_slist_append(headers, "Content-Type: application/json");
  headers = curl_slist_append(headers, "Accept: application/json");
  headers = curl_slist_append(headers, "Expect:");  // no 100-continue round trip for large bodies
  std::string auth;
  if (!api_key.empty()) {
    auth = "Authorization: Bearer " + api_key;
    headers = curl_slist_append(headers, auth.c_str());
  }
  char errbuf[CURL_ERROR_SIZE] = {0};
  curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl, CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(curl, CURLOPT_POST, 1L);
  curl_easy_setopt(curl, CURLOPT_POSTFIELDS, body.data());
  curl_easy_setopt(curl, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(body.size()));
  curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(curl, CURLOPT_ACCEPT_ENCODING, "");  // whatever compression libcurl can undo
  curl_easy_setopt(curl, CURLOPT_FOLLOWLOCATION, 0L);
  curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(std::ceil(connect_timeout_s * 1000)));
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, static_cast<long>(std::ceil(request_timeout_s * 1000)));
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, WriteBody);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &attempt.body);
  curl_easy_setopt(curl, CURLOPT_HEADERFUNCTION, ReadHeader);
  curl_easy_setopt(curl, CURLOPT_HEADERDATA, &attempt);
  curl_easy_setopt(curl, CURLOPT_ERRORBUFFER, errbuf);
  const auto t0 = std::chrono::steady_clock::now();
  const CURLcode rc = curl_easy_perform(curl);
  attempt.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (rc == CURLE_OK) {
    long status = 0;
    curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &status);
    attempt.status = status;
  } else {
    attempt.timed_out = rc == CURLE_OPERATION_TIMEDOUT;
    attempt.transport_error = errbuf[0] != 0 ? std::string(errbuf) : std::string(curl_easy_strerror(rc));
    attempt.body.clear();
  }
  curl_slist_free_all(headers);
  curl_easy_cleanup(curl);
  // The Authorization line is gone with the list; wipe our copy of it too.
  std::fill(auth.begin(), auth.end(), '\0');
  return attempt;
}

ChatClient::ChatClient(LlmOptions options, fs::path transcript, json header, fs::path replay)
    : opt_(std::move(options)), transcript_path_(std::move(transcript)), replay_path_(std::move(replay)),
      rng_(opt_.jitter_seed) {
  if (!replay_path_.empty()) {
    std::error_code ec;
    APPL_CHECK(fs::is_regular_file(replay_path_, ec), "--replay '", replay_path_.string(),
               "': does not exist or is not a file");
    std::ifstream in(replay_path_);
    APPL_CHECK(in.is_open(), "--replay '", replay_path_.string(), "': cannot be read");
    std::string line;
    int line_no = 0;
    bool header_seen = false;
    while (std::getline(in, line)) {
      ++line_no;
      if (Trim(line).empty()) continue;
      json j;
      try {
        j = json::parse(line);
      } catch (const json::exception& e) {
        throw Error("--replay '" + replay_path_.string() + "':" + std::to_string(line_no) + ": not JSON (" +
                    e.what() + ")");
      }
      const std::string kind = j.value("kind", "");
      if (kind == "header") {
        APPL_CHECK(j.value("format", "") == "appl-llm-transcript", "--replay '", replay_path_.string(), "':",
                   line_no, ": format '", j.value("format", ""), "' (expected appl-llm-transcript)");
        if (opt_.model.empty()) opt_.model = j.value("model", "");
        replay_header_ = j;
        header_seen = true;
      } else if (kind == "exchange") {
        APPL_CHECK(j.contains("request_sha256") && j.contains("request") && j.contains("outcome"), "--replay '",
                   replay_path_.string(), "':", line_no, ": an exchange without request_sha256, request or outcome");
        replay_.push_back(std::move(j));
      }
    }
    APPL_CHECK(header_seen, "--replay '", replay_path_.string(), "': no header line (not an llm.jsonl transcript)");
  }
  APPL_CHECK(!opt_.model.empty(), "llm model: must be given (--llm-model, or APPL_LLM_MODEL)");
  opt_.Validate();
  if (!opt_.sleep)
    opt_.sleep = [](double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); };

  fs::create_directories(transcript_path_.parent_path().empty() ? fs::path(".") : transcript_path_.parent_path());
  transcript_.open(transcript_path_, std::ios::out | std::ios::app);
  APPL_CHECK(transcript_.is_open(), "llm transcript ", transcript_path_.string(), ": cannot be created");
  json h = {{"kind", "header"},
            {"format", "appl-llm-transcript"},
            {"version", 1},
            {"base_url", opt_.base_url},
            {"endpoint", "/chat/completions"},
            {"model", opt_.model},
            {"temperature", opt_.temperature},
            {"max_tokens", opt_.max_tokens},
            {"max_requests", opt_.max_requests},
            {"max_retries", opt_.max_retries},
            {"request_timeout_s", opt_.request_timeout_s},
            {"context_turns", opt_.context_turns},
            {"replay", replay_path_.empty() ? json(nullptr) : json(replay_path_.string())},
            {"resume", !replay_path_.empty() && opt_.resume}};
  if (header.is_object())
    for (auto it = header.begin(); it != header.end(); ++it) h[it.key()] = it.value();
  Append(std::move(h));
}

ChatClient::~ChatClient() = default;

void ChatClient::Append(json line) {
  transcript_ << Redact(line.dump(), opt_.api_key) << "\n";
  transcript_.flush();
  APPL_CHECK(transcript_.good(), "llm transcript ", transcript_path_.string(), ": write failed");
}

double ChatClient::Backoff(int retry, double retry_after_s) {
  // Exponential growth, then a jitter factor in [0.5, 1) drawn from the seeded generator.
  const double base = std::min(opt_.backoff_max_s, opt_.backoff_initial_s * std::pow(2.0, retry));
  const double u = std::uniform_real_distribution<double>(0.0, 1.0)(rng_);
  double wait = base * (0.5 + 0.5 * u);
  if (retry_after_s >= 0) wait = std::min(opt_.backoff_max_s, std::max(wait, retry_after_s));
  return wait;
}

ChatReply ChatClient::Complete(const json& messages, const json& tools) {
  if (requests_ >= opt_.max_requests)
    throw LlmBudgetExhausted("llm max_requests " + std::to_string(opt_.max_requests) +
                             ": the request budget of this session is spent");
  const int index = requests_++;
  json body = {{"model", opt_.model},
               {"messages", messages},
               {"temperature", opt_.temperature},
               {"max_tokens", opt_.max_tokens}};
  if (tools.is_array() && !tools.empty()) {
    body["tools"] = tools;
    body["tool_choice"] = "auto";
  }
  const std::string text = body.dump();
  const std::string sha = Sha256Hex(text);
  const std::string url = opt_.base_url.back() == '/' ? opt_.base_url + "chat/completions"
                                                      : opt_.base_url + "/chat/completions";
  json line = {{"kind", "exchange"},
               {"index", index},
               {"request_sha256", sha},
               {"url", url},
               {"headers", {{"Content-Type", "application/json"}, {"Authorization", opt_.api_key.empty() ? "(none)" : "(removed)"}}},
               {"request", body}};

  const bool recorded = replaying() && index < static_cast<int>(replay_.size());
  if (replaying() && !recorded && !opt_.resume)
    throw LlmReplayDivergence("--replay '" + replay_path_.string() + "': request " + std::to_string(index) +
                              " was not recorded (the transcript holds " + std::to_string(replay_.size()) +
                              " requests)");
  if (recorded) {
    const json& rec = replay_[index];
    if (rec.at("request_sha256").get<std::string>() != sha) {
      const json patch = json::diff(rec.at("request"), body);
      std::string field = "(the canonical text)", detail;
      if (!patch.empty()) {
        field = patch[0].value("path", std::string("/"));
        const std::string op = patch[0].value("op", std::string("?"));
        std::string before = "(absent)";
        try {
          before = rec.at("request").at(json::json_pointer(field)).dump();
        } catch (const json::exception&) {
        }
        detail = " (" + op + "; recorded " + Snippet(before, 160) + ", now " +
                 Snippet(patch[0].contains("value") ? patch[0].at("value").dump() : std::string("(absent)"), 160) + ")";
      }
      throw LlmReplayDivergence("--replay '" + replay_path_.string() + "': request " + std::to_string(index) +
                                " differs from the recorded one at field " + field + detail + "; recorded sha256 " +
                                rec.at("request_sha256").get<std::string>() + ", now " + sha);
    }
  }
  if (recorded && (replay_[index].at("outcome") == "ok" || !opt_.resume)) {
    const json& rec = replay_[index];
    ++replayed_;
    line["replayed"] = true;
    line["attempts"] = json::array();
    line["outcome"] = rec.at("outcome");
    if (rec.contains("status")) line["status"] = rec.at("status");
    if (rec.at("outcome") != "ok") {
      line["error"] = rec.value("error", std::string("(unrecorded)"));
      Append(line);
      throw LlmUnavailable(line["error"].get<std::string>());
    }
    line["response"] = rec.at("response");
    Append(line);
    ChatReply reply = ParseChatReply(rec.at("response"), index);
    prompt_tokens_ += reply.prompt_tokens;
    completion_tokens_ += reply.completion_tokens;
    return reply;
  }

  if (replaying()) line["resumed"] = true;  // past the recording: the live model answers
  json attempts = json::array();
  std::string last_failure;
  for (int attempt = 0; attempt <= opt_.max_retries; ++attempt) {
    HttpAttempt a = HttpPostJson(url, opt_.api_key, text, opt_.connect_timeout_s, opt_.request_timeout_s);
    ++attempts_;
    json rec = {{"attempt", attempt + 1},
                {"status", a.status},
                {"timed_out", a.timed_out},
                {"wall_s", a.wall_s}};
    if (!a.transport_error.empty()) rec["transport_error"] = a.transport_error;
    bool retry = false;
    if (a.status == 200) {
      json parsed;
      std::optional<ChatReply> reply;
      std::string problem;
      try {
        parsed = json::parse(a.body);
        reply = ParseChatReply(parsed, index);
      } catch (const std::exception& e) {
        problem = e.what();
      }
      if (reply) {
        attempts.push_back(rec);
        line["attempts"] = attempts;
        line["outcome"] = "ok";
        line["status"] = 200;
        line["response"] = parsed;
        Append(line);
        prompt_tokens_ += reply->prompt_tokens;
        completion_tokens_ += reply->completion_tokens;
        return *reply;
      }
      // A 200 without a readable completion (a proxy's HTML page, a cut body): retry.
      last_failure = "HTTP 200 with an unreadable body (" + Snippet(problem, 200) + "): " + Snippet(a.body);
      rec["error"] = Redact(last_failure, opt_.api_key);
      retry = true;
    } else {
      last_failure = Describe(a);
      if (a.status != 0) rec["body"] = Redact(Snippet(a.body, 2000), opt_.api_key);
      retry = Retryable(a);
    }
    if (!retry) {
      attempts.push_back(rec);
      line["attempts"] = attempts;
      line["outcome"] = "error";
      line["status"] = a.status;
      line["error"] = Redact("request " + std::to_string(index) + " to " + url + ": " + last_failure +
                                 " (not retryable)",
                             opt_.api_key);
      Append(line);
      throw LlmUnavailable(line["error"].get<std::string>());
    }
    if (attempt < opt_.max_retries) {
      const double wait = Backoff(attempt, a.retry_after_s);
      rec["wait_s"] = wait;
      waits_.push_back(wait);
      ++retries_;
      attempts.push_back(rec);
      opt_.sleep(wait);
    } else {
      attempts.push_back(rec);
    }
  }
  line["attempts"] = attempts;
  line["outcome"] = "error";
  line["error"] = Redact("request " + std::to_string(index) + " to " + url + ": " +
                             std::to_string(opt_.max_retries + 1) + " attempts failed; the last: " + last_failure,
                         opt_.api_key);
  Append(line);
  throw LlmUnavailable(line["error"].get<std::string>());
}

}  // namespace appl::agent
