# Sleeps the fixed-sleep check must find (marked FOUND with their ms) and not.
import time
from time import sleep


def fixture(step):
    time.sleep(0.5)  # FOUND 500
    sleep(2)  # FOUND 2000
    time.sleep(0.1)
    time.sleep(step)
    # time.sleep(10) in a comment
