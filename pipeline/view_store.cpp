#include "view_store.h"

#include <algorithm>
#include <utility>

#include "journal_writer.h"

namespace calibd {

bool ViewStore::Ticket::wait() const
{
	return !writer || writer->waitWritten(record);
}

ViewStore::ViewStore() : views_(std::make_shared<const std::vector<View>>()) {}

ViewStore::Views ViewStore::snapshot() const
{
	std::lock_guard lock(mutex_);
	return views_;
}

void ViewStore::publish(std::shared_ptr<const std::vector<View>> next)
{
	size_ = next->size();
	views_ = std::move(next);
}

ViewStore::Ticket ViewStore::ticket(uint64_t record) const
{
	return Ticket{ writer_, record };
}

void ViewStore::restore(std::string dir, std::shared_ptr<JournalWriter> writer, std::vector<View> views,
			uint64_t lastViewId, std::string openError)
{
	std::lock_guard lock(mutex_);
	dir_ = std::move(dir);
	openError_ = writer ? std::string() : std::move(openError);
	writer_ = std::move(writer);
	nextId_ = std::max(nextId_, lastViewId + 1);
	for (const View &v : views)
		nextId_ = std::max(nextId_, v.id + 1);
	publish(std::make_shared<const std::vector<View>>(std::move(views)));
}

ViewStore::Ticket ViewStore::add(View *view)
{
	std::lock_guard lock(mutex_);
	view->id = nextId_++;
	auto next = std::make_shared<std::vector<View>>(*views_);
	next->push_back(*view);
	publish(std::move(next));
	return ticket(writer_ ? writer_->appendView(*view) : 0);
}

bool ViewStore::replaceCorners(uint64_t id, std::vector<cv::Point2f> corners, int frames, Ticket *t)
{
	std::lock_guard lock(mutex_);
	const auto it = std::find_if(views_->begin(), views_->end(), [&](const View &v) { return v.id == id; });
	if (it == views_->end())
		return false;
	auto next = std::make_shared<std::vector<View>>(*views_);
	View &v = (*next)[it - views_->begin()];
	v.corners = std::move(corners);
	v.cornerCovariance.clear(); // an average of frames: its own covariance is not measured
	v.frames = frames;
	*t = ticket(writer_ ? writer_->appendView(v) : 0);
	publish(std::move(next));
	return true;
}

bool ViewStore::discard(uint64_t id, Ticket *t)
{
	std::lock_guard lock(mutex_);
	auto next = std::make_shared<std::vector<View>>();
	for (const View &v : *views_)
		if (v.id != id)
			next->push_back(v);
	if (next->size() == views_->size())
		return false;
	publish(std::move(next));
	*t = ticket(writer_ ? writer_->appendDiscard(id) : 0);
	return true;
}

ViewStore::Ticket ViewStore::reset()
{
	std::lock_guard lock(mutex_);
	publish(std::make_shared<const std::vector<View>>());
	return ticket(writer_ ? writer_->appendReset() : 0);
}

bool ViewStore::whileKept(uint64_t id, const std::function<void()> &tell) const
{
	std::lock_guard lock(mutex_);
	if (std::none_of(views_->begin(), views_->end(), [&](const View &v) { return v.id == id; }))
		return false;
	tell();
	return true;
}

std::string ViewStore::directory() const
{
	std::lock_guard lock(mutex_);
	return dir_;
}

std::string ViewStore::journalError() const
{
	std::shared_ptr<JournalWriter> w;
	{
		std::lock_guard lock(mutex_);
		if (!writer_)
			return openError_;
		w = writer_;
	}
	return w->error();
}

} // namespace calibd
