//! Expressions for `custom` scenes: the initial field, an exact solution and K as functions
//! of position (x, y, z, r = |x|) and time t.
//!
//! Grammar: numbers, `+ - * / ^` (right-associative, binding tighter than unary minus:
//! `-x^2 = -(x^2)`), parentheses, the constants `pi` and `e`, and the functions sin cos tan
//! asin acos atan sinh cosh tanh exp log (natural) sqrt abs floor step (1 for x > 0, else 0)
//! with one argument, and atan2 min max pow with two.

use std::fmt;

/// A parsed expression. Two expressions are equal when their source text is but for
/// whitespace, and it prints (Display) as that text.
#[derive(Clone)]
pub struct Expr {
    source: String,
    root: Node,
}

impl Expr {
    /// The source without whitespace: the same expression however it is spaced (no two
    /// tokens of a valid expression run together when the spaces between them go).
    fn canonical(&self) -> String {
        self.source.split_whitespace().collect()
    }
}

/// The canonical text: what a checkpoint's scene fingerprint holds, so a re-spaced
/// expression resumes a run (it was refused as a different scene).
impl fmt::Debug for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.canonical())
    }
}

/// The expression as the scene wrote it.
impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.source)
    }
}

impl PartialEq for Expr {
    fn eq(&self, other: &Self) -> bool {
        self.canonical() == other.canonical()
    }
}

#[derive(Clone, Debug)]
enum Node {
    Num(f64),
    Var(Var),
    Neg(Box<Node>),
    Bin(char, Box<Node>, Box<Node>),
    Call(Func, Vec<Node>),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Var {
    X,
    Y,
    Z,
    R,
    T,
}

#[derive(Clone, Copy, Debug)]
enum Func {
    One(fn(f64) -> f64),
    Two(fn(f64, f64) -> f64),
}

/// A parse error with the byte offset where it was found.
#[derive(Clone, Debug, PartialEq)]
pub struct ExprError {
    /// Byte offset into the expression.
    pub at: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ExprError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at character {}: {}", self.at + 1, self.message)
    }
}

fn function(name: &str) -> Option<Func> {
    use Func::*;
    Some(match name {
        "sin" => One(f64::sin),
        "cos" => One(f64::cos),
        "tan" => One(f64::tan),
        "asin" => One(f64::asin),
        "acos" => One(f64::acos),
        "atan" => One(f64::atan),
        "sinh" => One(f64::sinh),
        "cosh" => One(f64::cosh),
        "tanh" => One(f64::tanh),
        "exp" => One(f64::exp),
        "log" => One(f64::ln),
        "sqrt" => One(f64::sqrt),
        "abs" => One(f64::abs),
        "floor" => One(f64::floor),
        "step" => One(|x| if x > 0.0 { 1.0 } else { 0.0 }),
        "atan2" => Two(f64::atan2),
        "min" => Two(f64::min),
        "max" => Two(f64::max),
        "pow" => Two(f64::powf),
        _ => return None,
    })
}

struct Parser<'a> {
    s: &'a [u8],
    pos: usize,
    allow_t: bool,
    /// The scene's dimensions: y is refused below 2 and z below 3 (every particle has 0 there).
    dim: usize,
    /// Open levels of the descent (parentheses, signs, exponents, arguments).
    nesting: usize,
}

/// The deepest an expression may nest, in the parser's descent and in its tree, which
/// evaluating and dropping it recurse through (a sum of n terms is n deep): 10 000
/// parentheses or a 10⁵-term sum overflowed the stack (a crash, exit 134) where they now get
/// an error.
const MAX_NESTING: usize = 1000;

impl Parser<'_> {
    fn err<T>(&self, message: impl Into<String>) -> Result<T, ExprError> {
        Err(ExprError {
            at: self.pos,
            message: message.into(),
        })
    }
    fn skip(&mut self) {
        while self.pos < self.s.len() && self.s[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }
    fn peek(&mut self) -> Option<u8> {
        self.skip();
        self.s.get(self.pos).copied()
    }
    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.pos += 1;
            true
        } else {
            false
        }
    }
    fn expr(&mut self) -> Result<Node, ExprError> {
        let mut left = self.term()?;
        let outer = self.nesting;
        while let Some(op @ (b'+' | b'-')) = self.peek() {
            self.pos += 1;
            self.deeper()?; // each operation of a chain deepens its left operand
            left = Node::Bin(op as char, Box::new(left), Box::new(self.term()?));
        }
        self.nesting = outer;
        Ok(left)
    }
    fn term(&mut self) -> Result<Node, ExprError> {
        let mut left = self.unary()?;
        let outer = self.nesting;
        while let Some(op @ (b'*' | b'/')) = self.peek() {
            self.pos += 1;
            self.deeper()?;
            left = Node::Bin(op as char, Box::new(left), Box::new(self.unary()?));
        }
        self.nesting = outer;
        Ok(left)
    }
    /// One more level, or the error past [`MAX_NESTING`].
    fn deeper(&mut self) -> Result<(), ExprError> {
        self.nesting += 1;
        if self.nesting > MAX_NESTING {
            return self.err(format!(
                "the expression nests more than {MAX_NESTING} levels deep (parentheses, signs, exponents, or the terms of one sum or product)"
            ));
        }
        Ok(())
    }
    fn unary(&mut self) -> Result<Node, ExprError> {
        // Every level of the descent passes here, so this bounds its recursion.
        self.deeper()?;
        let node = self.signed();
        self.nesting -= 1;
        node
    }
    fn signed(&mut self) -> Result<Node, ExprError> {
        if self.eat(b'-') {
            return Ok(Node::Neg(Box::new(self.unary()?)));
        }
        if self.eat(b'+') {
            return self.unary();
        }
        self.power()
    }
    fn power(&mut self) -> Result<Node, ExprError> {
        let base = self.atom()?;
        if self.eat(b'^') {
            return Ok(Node::Bin('^', Box::new(base), Box::new(self.unary()?)));
        }
        Ok(base)
    }
    fn atom(&mut self) -> Result<Node, ExprError> {
        match self.peek() {
            None => self.err("unexpected end of expression"),
            Some(b'(') => {
                self.pos += 1;
                let inner = self.expr()?;
                if !self.eat(b')') {
                    return self.err("expected `)`");
                }
                Ok(inner)
            }
            Some(c) if c.is_ascii_digit() || c == b'.' => {
                let start = self.pos;
                while self.pos < self.s.len()
                    && (self.s[self.pos].is_ascii_digit() || self.s[self.pos] == b'.')
                {
                    self.pos += 1;
                }
                if self.pos < self.s.len() && (self.s[self.pos] == b'e' || self.s[self.pos] == b'E')
                {
                    let save = self.pos;
                    self.pos += 1;
                    if self.pos < self.s.len()
                        && (self.s[self.pos] == b'+' || self.s[self.pos] == b'-')
                    {
                        self.pos += 1;
                    }
                    if self.pos < self.s.len() && self.s[self.pos].is_ascii_digit() {
                        while self.pos < self.s.len() && self.s[self.pos].is_ascii_digit() {
                            self.pos += 1;
                        }
                    } else {
                        self.pos = save; // `2e` is not an exponent; the `e` is then refused
                    }
                }
                let text = std::str::from_utf8(&self.s[start..self.pos]).expect("ascii");
                match text.parse::<f64>() {
                    Ok(v) => Ok(Node::Num(v)),
                    Err(_) => {
                        self.pos = start;
                        self.err(format!("bad number `{text}`"))
                    }
                }
            }
            Some(c) if c.is_ascii_alphabetic() => {
                let start = self.pos;
                while self.pos < self.s.len()
                    && (self.s[self.pos].is_ascii_alphanumeric() || self.s[self.pos] == b'_')
                {
                    self.pos += 1;
                }
                let name = std::str::from_utf8(&self.s[start..self.pos]).expect("ascii");
                if self.peek() == Some(b'(') {
                    let Some(f) = function(name) else {
                        self.pos = start;
                        return self.err(format!("unknown function `{name}`"));
                    };
                    self.pos += 1;
                    let mut args = vec![self.expr()?];
                    while self.eat(b',') {
                        args.push(self.expr()?);
                    }
                    if !self.eat(b')') {
                        return self.err("expected `)` or `,`");
                    }
                    let want = match f {
                        Func::One(_) => 1,
                        Func::Two(_) => 2,
                    };
                    if args.len() != want {
                        self.pos = start;
                        return self.err(format!(
                            "`{name}` takes {want} argument(s), got {}",
                            args.len()
                        ));
                    }
                    return Ok(Node::Call(f, args));
                }
                let axis = match name {
                    "y" => Some(2),
                    "z" => Some(3),
                    _ => None,
                };
                if axis.is_some_and(|a| a > self.dim) {
                    self.pos = start;
                    let axes = ["x", "x, y"][self.dim - 1];
                    return self.err(format!(
                        "`{name}` is 0 at every particle of a {}D scene (its coordinates are {axes}); \
                         an expression that reads it is wrong there",
                        self.dim
                    ));
                }
                Ok(match name {
                    "x" => Node::Var(Var::X),
                    "y" => Node::Var(Var::Y),
                    "z" => Node::Var(Var::Z),
                    "r" => Node::Var(Var::R),
                    "t" if self.allow_t => Node::Var(Var::T),
                    "pi" => Node::Num(std::f64::consts::PI),
                    "e" => Node::Num(std::f64::consts::E),
                    _ => {
                        self.pos = start;
                        let axes = ["x", "x, y", "x, y, z"][self.dim - 1];
                        let vars = if self.allow_t {
                            format!("{axes}, r, t")
                        } else {
                            format!("{axes}, r")
                        };
                        return self.err(format!("unknown name `{name}`; the variables are {vars} and the constants pi, e"));
                    }
                })
            }
            Some(c) => self.err(format!("unexpected `{}`", c as char)),
        }
    }
}

impl Expr {
    /// Parses `source`; `t` is a variable only when `allow_t` (exact solutions). Any of x, y,
    /// z may appear ([`Expr::parse_in`] refuses the axes a scene does not have).
    pub fn parse(source: &str, allow_t: bool) -> Result<Expr, ExprError> {
        Expr::parse_in(source, allow_t, 3)
    }

    /// [`Expr::parse`] for a scene of `dim` dimensions (1–3): y below 2 and z below 3 are
    /// errors, not a silent 0.
    pub fn parse_in(source: &str, allow_t: bool, dim: usize) -> Result<Expr, ExprError> {
        let dim = dim.clamp(1, 3);
        if !source.is_ascii() {
            let at = source
                .char_indices()
                .find(|(_, c)| !c.is_ascii())
                .map_or(0, |(i, _)| i);
            return Err(ExprError {
                at,
                message: "only ASCII characters are allowed".into(),
            });
        }
        let mut p = Parser {
            s: source.as_bytes(),
            pos: 0,
            allow_t,
            dim,
            nesting: 0,
        };
        let root = p.expr()?;
        if p.peek().is_some() {
            return p.err("unexpected trailing input");
        }

        Ok(Expr {
            source: source.to_string(),
            root,
        })
    }

    /// The text it was parsed from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Its value at position `x` and time `t`.
    pub fn eval(&self, x: [f64; 3], t: f64) -> f64 {
        eval(&self.root, x, t)
    }
}

fn eval(n: &Node, x: [f64; 3], t: f64) -> f64 {
    match n {
        Node::Num(v) => *v,
        Node::Var(Var::X) => x[0],
        Node::Var(Var::Y) => x[1],
        Node::Var(Var::Z) => x[2],
        Node::Var(Var::R) => (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt(),
        Node::Var(Var::T) => t,
        Node::Neg(a) => -eval(a, x, t),
        Node::Bin(op, a, b) => {
            let (a, b) = (eval(a, x, t), eval(b, x, t));
            match op {
                '+' => a + b,
                '-' => a - b,
                '*' => a * b,
                '/' => a / b,
                _ => a.powf(b),
            }
        }
        Node::Call(Func::One(f), args) => f(eval(&args[0], x, t)),
        Node::Call(Func::Two(f), args) => f(eval(&args[0], x, t), eval(&args[1], x, t)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &str) -> f64 {
        Expr::parse(s, true).unwrap().eval([0.5, -2.0, 3.0], 0.25)
    }

    #[test]
    fn arithmetic_precedence_and_functions() {
        assert_eq!(v("1 + 2 * 3"), 7.0);
        assert_eq!(v("(1 + 2) * 3"), 9.0);
        assert_eq!(v("2 ^ 3 ^ 2"), 512.0); // right-associative
        assert_eq!(v("-2 ^ 2"), -4.0); // unary minus binds looser than ^
        assert_eq!(v("2e3 + 1.5E-1"), 2000.15);
        // No implicit multiplication: `2e` is an error, `2*e` is meant.
        assert!(Expr::parse("2e", false).is_err());
        assert_eq!(v("2*e"), 2.0 * std::f64::consts::E);
        assert_eq!(v("x * y + z"), 0.5 * -2.0 + 3.0);
        assert_eq!(v("r"), (0.25f64 + 4.0 + 9.0).sqrt());
        assert_eq!(v("t"), 0.25);
        assert_eq!(v("max(x, y) + min(x, y)"), 0.5 - 2.0);
        assert_eq!(v("atan2(y, x)"), (-2.0f64).atan2(0.5));
        assert_eq!(v("step(x) + step(y)"), 1.0);
        assert_eq!(v("exp(-x^2 / 0.01)"), (-25.0f64).exp());
        assert!((v("sin(pi / 2)") - 1.0).abs() < 1e-16);
    }

    #[test]
    fn too_deep_an_expression_is_an_error_not_a_crash() {
        // Each of these overflowed the stack, in the parser or in evaluating and dropping
        // the tree; at the limit they parse and evaluate.
        let nested = |n: usize| format!("{}1{}", "(".repeat(n), ")".repeat(n));
        let sum = |n: usize| vec!["x"; n].join("+");
        let signs = |n: usize| format!("{}1", "-".repeat(n));
        for too_deep in [
            nested(10_000),
            sum(100_000),
            signs(10_000),
            format!("2^{}", sum(5000)),
        ] {
            let e = Expr::parse(&too_deep, false).unwrap_err();
            assert!(e.message.contains("nests more than 1000"), "{}", e.message);
        }
        assert_eq!(v(&nested(300)), 1.0);
        assert_eq!(v(&sum(300)), 150.0);
    }

    #[test]
    fn an_axis_the_scene_lacks_is_an_error_at_its_place() {
        // y in 1D and z in 1D or 2D are 0 at every particle: a mistake to point at, not a 0.
        let e = Expr::parse_in("x + 2*y", false, 1).unwrap_err();
        assert_eq!(e.at, 6);
        assert!(
            e.message
                .contains("`y` is 0 at every particle of a 1D scene"),
            "{e}"
        );
        let e = Expr::parse_in("exp(-r^2) * z", true, 2).unwrap_err();
        assert_eq!(e.at, 12);
        assert!(e.message.contains("coordinates are x, y"), "{e}");
        // The axes a scene has, and r (a distance in any dimension), parse.
        assert!(Expr::parse_in("x + r + t", true, 1).is_ok());
        assert!(Expr::parse_in("x * y", false, 2).is_ok());
        assert!(Expr::parse_in("x * y * z", false, 3).is_ok());
        // Names that begin with an axis letter are still names (`zeta` is unknown, not z).
        let e = Expr::parse_in("zeta", false, 1).unwrap_err();
        assert!(e.message.contains("unknown name `zeta`"), "{e}");
    }

    #[test]
    fn errors_name_the_place() {
        let e = Expr::parse("1 + foo", false).unwrap_err();
        assert_eq!(e.at, 4);
        assert!(e.message.contains("unknown name `foo`"), "{e}");
        assert!(Expr::parse("t", false)
            .unwrap_err()
            .message
            .contains("unknown name `t`"));
        assert!(Expr::parse("sin(1, 2)", false)
            .unwrap_err()
            .message
            .contains("takes 1"));
        assert!(Expr::parse("bar(1)", false)
            .unwrap_err()
            .message
            .contains("unknown function"));
        assert!(Expr::parse("(1 + 2", false)
            .unwrap_err()
            .message
            .contains("expected `)`"));
        assert!(Expr::parse("1 2", false)
            .unwrap_err()
            .message
            .contains("trailing"));
        assert!(Expr::parse("", false)
            .unwrap_err()
            .message
            .contains("end of expression"));
        assert!(Expr::parse("1.2.3", false)
            .unwrap_err()
            .message
            .contains("bad number"));
        assert!(Expr::parse("x²", false)
            .unwrap_err()
            .message
            .contains("ASCII"));
    }
}
