#include "appl/prior/expr.h"

#include <cctype>
#include <cstdlib>

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::prior {
namespace {

struct Token {
  enum class Type { kNumber, kString, kName, kOp, kEnd } type;
  std::string text;
  double number = 0;
  int pos = 0;
};

constexpr int kMaxDepth = 64;       // nesting limit (deep input must not exhaust the stack)
constexpr size_t kMaxLength = 4096;  // characters per expression

std::vector<Token> Tokenize(const std::string& s) {
  APPL_CHECK(s.size() <= kMaxLength, "expression is ", s.size(), " characters long; the limit is ",
             kMaxLength);
  std::vector<Token> out;
  size_t i = 0;
  while (i < s.size()) {
    const char c = s[i];
    if (std::isspace(static_cast<unsigned char>(c))) {
      ++i;
      continue;
    }
    Token t;
    t.pos = static_cast<int>(i);
    if (std::isdigit(static_cast<unsigned char>(c)) ||
        (c == '.' && i + 1 < s.size() && std::isdigit(static_cast<unsigned char>(s[i + 1])))) {
      size_t j = i;
      while (j < s.size() && (std::isdigit(static_cast<unsigned char>(s[j])) || s[j] == '.')) ++j;
      if (j < s.size() && (s[j] == 'e' || s[j] == 'E')) {
        size_t k = j + 1;
        if (k < s.size() && (s[k] == '+' || s[k] == '-')) ++k;
        if (k < s.size() && std::isdigit(static_cast<unsigned char>(s[k]))) {
          j = k;
          while (j < s.size() && std::isdigit(static_cast<unsigned char>(s[j]))) ++j;
        }
      }
      t.type = Token::Type::kNumber;
      t.text = s.substr(i, j - i);
      t.number = ParseDouble(t.text, "number at column " + std::to_string(i + 1));
      i = j;
    } else if (std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == '$') {
      size_t j = i + 1;
      while (j < s.size() && (std::isalnum(static_cast<unsigned char>(s[j])) || s[j] == '_')) ++j;
      t.type = Token::Type::kName;
      t.text = s.substr(i, j - i);
      i = j;
    } else if (c == '"' || c == '\'') {
      const size_t j = s.find(c, i + 1);
      APPL_CHECK(j != std::string::npos, "at column ", i + 1, ": unterminated string");
      t.type = Token::Type::kString;
      t.text = s.substr(i + 1, j - i - 1);
      i = j + 1;
    } else {
      static const char* kTwo[] = {"<=", ">=", "==", "!=", "&&", "||"};
      std::string op(1, c);
      for (const char* two : kTwo)
        if (s.compare(i, 2, two) == 0) op = two;
      APPL_CHECK(op.size() == 2 || std::string("+-*/()[],.<>!").find(c) != std::string::npos,
                 "at column ", i + 1, ": unexpected character '", std::string(1, c), "'");
      t.type = Token::Type::kOp;
      t.text = op;
      i += op.size();
    }
    out.push_back(t);
  }
  Token end;
  end.type = Token::Type::kEnd;
  end.pos = static_cast<int>(s.size());
  out.push_back(end);
  return out;
}

class Parser {
 public:
  explicit Parser(std::vector<Token> tokens) : t_(std::move(tokens)) {}

  ExprPtr Parse() {
    ExprPtr e = Or(0);
    Expect(Token::Type::kEnd, "", "end of expression");
    return e;
  }

 private:
  const Token& Peek() const { return t_[i_]; }
  bool IsOp(const char* op) const { return Peek().type == Token::Type::kOp && Peek().text == op; }
  std::string Describe(const Token& t) const { return t.type == Token::Type::kEnd ? "end of expression" : t.text; }

  void Expect(Token::Type type, const char* text, const char* what) {
    const Token& t = Peek();
    if (t.type != type || (type == Token::Type::kOp && t.text != text)) {
      throw Error(internal::Concat("at column ", t.pos + 1, ": expected ", what, ", got '", Describe(t), "'"));
    }
    ++i_;
  }

  void Depth(int d) const {
    APPL_CHECK(d < kMaxDepth, "at column ", Peek().pos + 1, ": expression nested deeper than ", kMaxDepth,
               " levels");
  }

  static ExprPtr Node(Expr::Kind k, int pos, std::string name = {}) {
    auto e = std::make_unique<Expr>();
    e->kind = k;
    e->pos = pos;
    e->name = std::move(name);
    return e;
  }

  ExprPtr Binary(const std::string& op, int pos, ExprPtr a, ExprPtr b) {
    auto e = Node(Expr::Kind::kBinary, pos, op);
    e->args.push_back(std::move(a));
    e->args.push_back(std::move(b));
    return e;
  }

  ExprPtr Or(int d) {
    Depth(d);
    ExprPtr e = And(d + 1);
    while (IsOp("||")) {
      const int pos = Peek().pos;
      ++i_;
      e = Binary("||", pos, std::move(e), And(d + 1));
    }
    return e;
  }
  ExprPtr And(int d) {
    ExprPtr e = Cmp(d);
    while (IsOp("&&")) {
      const int pos = Peek().pos;
      ++i_;
      e = Binary("&&", pos, std::move(e), Cmp(d));
    }
    return e;
  }
  ExprPtr Cmp(int d) {
    ExprPtr e = Add(d);
    for (const char* op : {"<", "<=", ">", ">=", "==", "!="}) {
      if (IsOp(op)) {
        const int pos = Peek().pos;
        ++i_;
        return Binary(op, pos, std::move(e), Add(d));
      }
    }
    return e;
  }
  ExprPtr Add(int d) {
    ExprPtr e = Mul(d);
    while (IsOp("+") || IsOp("-")) {
      const std::string op = Peek().text;
      const int pos = Peek().pos;
      ++i_;
      e = Binary(op, pos, std::move(e), Mul(d));
    }
    return e;
  }
  ExprPtr Mul(int d) {
    ExprPtr e = Unary(d);
    while (IsOp("*") || IsOp("/")) {
      const std::string op = Peek().text;
      const int pos = Peek().pos;
      ++i_;
      e = Binary(op, pos, std::move(e), Unary(d));
    }
    return e;
  }
  ExprPtr Unary(int d) {
    Depth(d);
    if (IsOp("-") || IsOp("!")) {
      auto e = Node(Expr::Kind::kUnary, Peek().pos, Peek().text);
      ++i_;
      e->args.push_back(Unary(d + 1));
      return e;
    }
    return Postfix(d);
  }
  std::vector<ExprPtr> Args(int d, const char* close) {
    std::vector<ExprPtr> args;
    if (IsOp(close)) {
      ++i_;
      return args;
    }
    while (true) {
      args.push_back(Or(d + 1));
      if (IsOp(",")) {
        ++i_;
        continue;
      }
      Expect(Token::Type::kOp, close, close[0] == ')' ? "',' or ')'" : "',' or ']'");
      return args;
    }
  }
  ExprPtr Postfix(int d) {
    ExprPtr e = Primary(d);
    while (true) {
      if (IsOp(".")) {
        ++i_;
        const Token name = Peek();
        Expect(Token::Type::kName, "", "a member or method name after '.'");
        if (IsOp("(")) {
          ++i_;
          auto m = Node(Expr::Kind::kMethod, name.pos, name.text);
          m->args.push_back(std::move(e));
          for (auto& a : Args(d, ")")) m->args.push_back(std::move(a));
          e = std::move(m);
        } else {
          auto m = Node(Expr::Kind::kMember, name.pos, name.text);
          m->args.push_back(std::move(e));
          e = std::move(m);
        }
      } else if (IsOp("[")) {
        const int pos = Peek().pos;
        ++i_;
        const Token idx = Peek();
        Expect(Token::Type::kNumber, "", "an index");
        APPL_CHECK(idx.number >= 0 && idx.number == static_cast<int>(idx.number) && idx.number < 1e6,
                   "at column ", idx.pos + 1, ": index must be a non-negative integer, got ", idx.text);
        Expect(Token::Type::kOp, "]", "']'");
        auto m = Node(Expr::Kind::kIndex, pos);
        m->index = static_cast<int>(idx.number);
        m->args.push_back(std::move(e));
        e = std::move(m);
      } else {
        return e;
      }
    }
  }
  ExprPtr Primary(int d) {
    Depth(d);
    const Token t = Peek();
    switch (t.type) {
      case Token::Type::kNumber: {
        ++i_;
        auto e = Node(Expr::Kind::kNumber, t.pos);
        e->number = t.number;
        return e;
      }
      case Token::Type::kString:
        ++i_;
        return Node(Expr::Kind::kString, t.pos, t.text);
      case Token::Type::kName: {
        ++i_;
        if (IsOp("(")) {
          ++i_;
          auto e = Node(Expr::Kind::kCall, t.pos, t.text);
          e->args = Args(d, ")");
          return e;
        }
        return Node(Expr::Kind::kName, t.pos, t.text);
      }
      case Token::Type::kOp:
        if (t.text == "(") {
          ++i_;
          ExprPtr e = Or(d + 1);
          Expect(Token::Type::kOp, ")", "')'");
          return e;
        }
        if (t.text == "[") {
          ++i_;
          auto e = Node(Expr::Kind::kVector, t.pos);
          e->args = Args(d, "]");
          APPL_CHECK(!e->args.empty(), "at column ", t.pos + 1, ": empty vector literal");
          return e;
        }
        break;
      case Token::Type::kEnd:
        break;
    }
    throw Error(internal::Concat("at column ", t.pos + 1, ": expected a number, name, '(' or '[', got '",
                                 Describe(t), "'"));
  }

  std::vector<Token> t_;
  size_t i_ = 0;
};

}  // namespace

ExprPtr ParseExpr(const std::string& text) { return Parser(Tokenize(text)).Parse(); }

std::string ToString(const Expr& e) {
  switch (e.kind) {
    case Expr::Kind::kNumber: return FormatDouble(e.number);
    case Expr::Kind::kString: return "\"" + e.name + "\"";
    case Expr::Kind::kName: return e.name;
    case Expr::Kind::kCall:
    case Expr::Kind::kMethod: {
      std::string out;
      size_t first = 0;
      if (e.kind == Expr::Kind::kMethod) {
        out = ToString(*e.args[0]) + ".";
        first = 1;
      }
      out += e.name + "(";
      for (size_t i = first; i < e.args.size(); ++i) out += (i > first ? ", " : "") + ToString(*e.args[i]);
      return out + ")";
    }
    case Expr::Kind::kMember: return ToString(*e.args[0]) + "." + e.name;
    case Expr::Kind::kIndex: return ToString(*e.args[0]) + "[" + std::to_string(e.index) + "]";
    case Expr::Kind::kUnary: return e.name + ToString(*e.args[0]);
    case Expr::Kind::kBinary:
      return "(" + ToString(*e.args[0]) + " " + e.name + " " + ToString(*e.args[1]) + ")";
    case Expr::Kind::kVector: {
      std::string out = "[";
      for (size_t i = 0; i < e.args.size(); ++i) out += (i ? ", " : "") + ToString(*e.args[i]);
      return out + "]";
    }
  }
  return "?";
}

}  // namespace appl::prior
