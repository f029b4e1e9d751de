#include "journal_writer.h"

#include <utility>

#include "view_journal.h"

namespace calibd {

JournalWriter::JournalWriter(std::unique_ptr<ViewJournal> journal, std::string logName)
	: journal_(std::move(journal)), path_(journal_ ? journal_->path() : std::string()),
	  log_(logs::pipeline(), std::move(logName))
{
	thread_ = std::thread([this] { run(); });
}

JournalWriter::~JournalWriter()
{
	{
		std::lock_guard lock(mutex_);
		stop_ = true;
		cv_.notify_all();
	}
	thread_.join();
}

uint64_t JournalWriter::appendView(const View &view)
{
	Record r;
	r.kind = Record::Kind::View;
	r.view = view;
	return enqueue(std::move(r));
}

uint64_t JournalWriter::appendDiscard(uint64_t viewId)
{
	Record r;
	r.kind = Record::Kind::Discard;
	r.viewId = viewId;
	return enqueue(std::move(r));
}

uint64_t JournalWriter::appendReset()
{
	Record r;
	r.kind = Record::Kind::Reset;
	return enqueue(std::move(r));
}

uint64_t JournalWriter::enqueue(Record r)
{
	std::lock_guard lock(mutex_);
	queue_.push_back(std::move(r));
	cv_.notify_all();
	return ++queued_;
}

bool JournalWriter::waitWritten(uint64_t ticket)
{
	std::unique_lock lock(mutex_);
	cv_.wait(lock, [&] { return written_ >= ticket; });
	return failed_.erase(ticket) == 0;
}

std::string JournalWriter::error() const
{
	std::lock_guard lock(mutex_);
	return error_;
}

// Drains the queue even when asked to stop: what was accepted is written.
void JournalWriter::run()
{
	std::unique_lock lock(mutex_);
	for (;;) {
		cv_.wait(lock, [this] { return stop_ || !queue_.empty(); });
		if (queue_.empty())
			return;
		Record r = std::move(queue_.front());
		queue_.pop_front();
		lock.unlock();
		std::string err;
		const int rc = write(r, &err);
		if (rc < 0)
			log_.error("view journal: {}", err);
		lock.lock();
		error_ = rc < 0 ? err : std::string();
		if (rc < 0)
			failed_.insert(written_ + 1);
		written_++;
		cv_.notify_all();
	}
}

int JournalWriter::write(const Record &r, std::string *error)
{
	switch (r.kind) {
	case Record::Kind::View:
		return journal_->appendView(r.view, error);
	case Record::Kind::Discard:
		return journal_->appendDiscard(r.viewId, error);
	case Record::Kind::Reset:
		return journal_->appendReset(error);
	}
	return 0;
}

} // namespace calibd
