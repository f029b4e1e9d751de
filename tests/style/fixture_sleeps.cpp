// Sleeps the fixed-sleep check must find (marked FOUND with their ms) and those
// it must leave alone. Not compiled.
#include <chrono>
#include <thread>
#include <unistd.h>

using namespace std::chrono_literals;

void fixture(std::chrono::milliseconds pause, int step)
{
	std::this_thread::sleep_for(1500ms);                             // FOUND 1500
	std::this_thread::sleep_for(std::chrono::milliseconds(800));     // FOUND 800
	std::this_thread::sleep_for(std::chrono::seconds{ 2 });          // FOUND 2000
	std::this_thread::sleep_for(1s);                                 // FOUND 1000
	std::this_thread::sleep_for(std::chrono::microseconds(200'000)); // FOUND 200
	usleep(250000);                                                  // FOUND 250
	sleep(3);                                                        // FOUND 3000
	std::this_thread::sleep_for(100ms);   // at the limit, not over it
	std::this_thread::sleep_for(20ms);
	std::this_thread::sleep_for(pause);   // a variable: not a fixed wait
	usleep(step);
	usleep(100000);
	// std::this_thread::sleep_for(5s); in a comment
	/* sleep_for(9s) */
}
