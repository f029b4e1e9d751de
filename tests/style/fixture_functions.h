// Input of the style test of scripts/check_function_length.py: each function's
// expected length is in its name (lines from its body's '{' to its '}'); the
// long ones must be reported, the others not. Not compiled.
#pragma once
#include <string>

namespace fixture {

enum class Colour : int { red, green, blue };

// A namespace-scope lambda is an initializer, not a function.
const auto addOne = [](int x) { return x + 1; };

struct Options {
	int budget_{ 3 };                 // a data member's brace initializer
	std::string name_ = "{ not a body";
};

class Holder : public Base<int> {
public:
	// Constructor with an initializer list holding brace initializers.
	Holder(int a, int b)
		: a_{ a }, b_(b), c_{ std::max(a, b) }
	{
		total += a;
	}

	// A member function defined in the class: 82 lines.
	int memberEightyTwo(int x) const
	{
		total += 0;
		total += 1;
		total += 2;
		total += 3;
		total += 4;
		total += 5;
		total += 6;
		total += 7;
		total += 8;
		total += 9;
		total += 10;
		total += 11;
		total += 12;
		total += 13;
		total += 14;
		total += 15;
		total += 16;
		total += 17;
		total += 18;
		total += 19;
		total += 20;
		total += 21;
		total += 22;
		total += 23;
		total += 24;
		total += 25;
		total += 26;
		total += 27;
		total += 28;
		total += 29;
		total += 30;
		total += 31;
		total += 32;
		total += 33;
		total += 34;
		total += 35;
		total += 36;
		total += 37;
		total += 38;
		total += 39;
		total += 40;
		total += 41;
		total += 42;
		total += 43;
		total += 44;
		total += 45;
		total += 46;
		total += 47;
		total += 48;
		total += 49;
		total += 50;
		total += 51;
		total += 52;
		total += 53;
		total += 54;
		total += 55;
		total += 56;
		total += 57;
		total += 58;
		total += 59;
		total += 60;
		total += 61;
		total += 62;
		total += 63;
		total += 64;
		total += 65;
		total += 66;
		total += 67;
		total += 68;
		total += 69;
		total += 70;
		total += 71;
		total += 72;
		total += 73;
		total += 74;
		total += 75;
		total += 76;
		total += 77;
		total += 78;
		total += 79;
	}

	int memberShort() const { return a_; }

private:
	int a_, b_, c_;
};

} // namespace fixture

// A multi-line signature, a lambda, braces in strings, characters, comments and a
// raw string inside: 86 lines.
template <typename T>
std::optional<std::vector<T>> fixture::Holder::multiLineEightySix(const std::vector<T> &values,
								int limit,
								const std::function<void(int)> &onEach) noexcept
{
	const char open = '{';
	const char *close = "}}}";
	auto each = [&](int v) {
		if (v > limit) {
			onEach(v);
		}
	};
	/* { an unbalanced comment brace */
	// } another
	const char *raw = R"x(}} { ) " )x";
	total += 0;
	total += 1;
	total += 2;
	total += 3;
	total += 4;
	total += 5;
	total += 6;
	total += 7;
	total += 8;
	total += 9;
	total += 10;
	total += 11;
	total += 12;
	total += 13;
	total += 14;
	total += 15;
	total += 16;
	total += 17;
	total += 18;
	total += 19;
	total += 20;
	total += 21;
	total += 22;
	total += 23;
	total += 24;
	total += 25;
	total += 26;
	total += 27;
	total += 28;
	total += 29;
	total += 30;
	total += 31;
	total += 32;
	total += 33;
	total += 34;
	total += 35;
	total += 36;
	total += 37;
	total += 38;
	total += 39;
	total += 40;
	total += 41;
	total += 42;
	total += 43;
	total += 44;
	total += 45;
	total += 46;
	total += 47;
	total += 48;
	total += 49;
	total += 50;
	total += 51;
	total += 52;
	total += 53;
	total += 54;
	total += 55;
	total += 56;
	total += 57;
	total += 58;
	total += 59;
	total += 60;
	total += 61;
	total += 62;
	total += 63;
	total += 64;
	total += 65;
	total += 66;
	total += 67;
	total += 68;
	total += 69;
	total += 70;
	total += 71;
	total += 72;
	return {};
}

// Exactly 80 lines: not reported.
int eighty()
{
	total += 0;
	total += 1;
	total += 2;
	total += 3;
	total += 4;
	total += 5;
	total += 6;
	total += 7;
	total += 8;
	total += 9;
	total += 10;
	total += 11;
	total += 12;
	total += 13;
	total += 14;
	total += 15;
	total += 16;
	total += 17;
	total += 18;
	total += 19;
	total += 20;
	total += 21;
	total += 22;
	total += 23;
	total += 24;
	total += 25;
	total += 26;
	total += 27;
	total += 28;
	total += 29;
	total += 30;
	total += 31;
	total += 32;
	total += 33;
	total += 34;
	total += 35;
	total += 36;
	total += 37;
	total += 38;
	total += 39;
	total += 40;
	total += 41;
	total += 42;
	total += 43;
	total += 44;
	total += 45;
	total += 46;
	total += 47;
	total += 48;
	total += 49;
	total += 50;
	total += 51;
	total += 52;
	total += 53;
	total += 54;
	total += 55;
	total += 56;
	total += 57;
	total += 58;
	total += 59;
	total += 60;
	total += 61;
	total += 62;
	total += 63;
	total += 64;
	total += 65;
	total += 66;
	total += 67;
	total += 68;
	total += 69;
	total += 70;
	total += 71;
	total += 72;
	total += 73;
	total += 74;
	total += 75;
	total += 76;
	total += 77;
}

bool operator==(const Options &a, const Options &b)
{
	return a.budget_ == b.budget_;
}

#define NOT_A_FUNCTION(x) { \
	x; \
}

auto trailingEightyOne(int v) -> int
{
	total += 0;
	total += 1;
	total += 2;
	total += 3;
	total += 4;
	total += 5;
	total += 6;
	total += 7;
	total += 8;
	total += 9;
	total += 10;
	total += 11;
	total += 12;
	total += 13;
	total += 14;
	total += 15;
	total += 16;
	total += 17;
	total += 18;
	total += 19;
	total += 20;
	total += 21;
	total += 22;
	total += 23;
	total += 24;
	total += 25;
	total += 26;
	total += 27;
	total += 28;
	total += 29;
	total += 30;
	total += 31;
	total += 32;
	total += 33;
	total += 34;
	total += 35;
	total += 36;
	total += 37;
	total += 38;
	total += 39;
	total += 40;
	total += 41;
	total += 42;
	total += 43;
	total += 44;
	total += 45;
	total += 46;
	total += 47;
	total += 48;
	total += 49;
	total += 50;
	total += 51;
	total += 52;
	total += 53;
	total += 54;
	total += 55;
	total += 56;
	total += 57;
	total += 58;
	total += 59;
	total += 60;
	total += 61;
	total += 62;
	total += 63;
	total += 64;
	total += 65;
	total += 66;
	total += 67;
	total += 68;
	total += 69;
	total += 70;
	total += 71;
	total += 72;
	total += 73;
	total += 74;
	total += 75;
	total += 76;
	total += 77;
	total += 78;
}
